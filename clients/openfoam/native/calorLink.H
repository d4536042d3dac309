/*---------------------------------------------------------------------------*\
    calorLink: one process's connections to Calor's coupling service, shared
    by every copy of the boundary conditions that use them.

    Part of the Calor OpenFOAM plug-in (GPL-3.0-or-later, see COPYING). It
    calls Calor's C client (calor.h).
\*---------------------------------------------------------------------------*/

#ifndef calorLink_H
#define calorLink_H

#include <string>
#include <vector>

#include "calor.h"

namespace Foam
{
namespace calor
{

//- One coupled patch's link to a domain: the connection, the domain handle
//  (this process's part when decomposed), and the coupling-step bookkeeping.
struct Link
{
    calor_client* client = nullptr;
    calor_domain* domain = nullptr;
    //- The domain's id on the daemon
    std::string id;
    //- The Calor boundary this patch couples to
    std::string boundary;
    //- The OpenFOAM patch that owns the link
    std::string patch;
    //- Faces of this process's part
    size_t faces = 0;
    //- OpenFOAM time index of the pending tentative step (-1: none)
    long timeIndex = -1;
    //- Coupling iterations (tentative steps) in the current time step
    int iterations = 0;
    //- Coupling iterations since the start
    long exchanges = 0;
    //- OpenFOAM time index of the last snapshot (-1: none)
    long snapshotIndex = -1;
};

//- The link named `key` (daemon, domain and boundary), made empty on first
//  use (`created` says so): the boundary condition connects it.
Link& link(const std::string& key, bool& created);

//- The link named `key`, or nullptr when none was made.
Link* find(const std::string& key);

//- Every link made in this process.
std::vector<Link*>& links();

//- The last error of a failed call on the link, as a message for a
//  FatalError: the status, the message, the field and the reason.
std::string error(const Link& l, calor_status s, const std::string& call);

//- Commits every link's pending tentative step (at exit, best effort).
void commitAll();

} // End namespace calor
} // End namespace Foam

#endif
