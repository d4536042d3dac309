/*---------------------------------------------------------------------------*\
    calorLink: one process's connections to Calor's coupling service, one
    per Calor domain, shared by every patch (of any region) that couples to
    that domain.

    Part of the Calor OpenFOAM plug-in (GPL-3.0-or-later, see COPYING). It
    calls Calor's C client (calor.h).

    A domain advances once per coupling iteration with the loads of all its
    patches: the first patch evaluated in an iteration steps the domain with
    every member patch's current loads (read from its field), and the other
    members take their wall temperatures from that step when they are
    evaluated. Patches of other regions, solved later in the same
    iteration, thus send the loads of their last evaluation.
\*---------------------------------------------------------------------------*/

#ifndef calorLink_H
#define calorLink_H

#include <string>
#include <vector>

#include "calor.h"
#include "fvMesh.H"

namespace Foam
{
namespace calor
{

//- One patch coupled to a Calor boundary of the link's domain.
struct Member
{
    //- The region's mesh and the field, which outlive the run's links
    const fvMesh* mesh = nullptr;
    word field;
    word patch;
    //- The Calor boundary this patch couples to
    std::string boundary;
    //- true: exchange flux; false: Robin
    bool flux = false;
    //- The fluid's conductivity [W/(m K)]
    scalar kappa = 0;
    //- Faces of this process's part of the patch
    size_t faces = 0;
    //- Loads of the last step (Robin: h, T_ref; flux: q in a) and the wall
    //  temperatures it answered
    std::vector<double> a, b, tw;
    //- The heat rate into the fluid [W] and the largest change of the wall
    //  temperature [K] of the last step, over every rank
    scalar heat = 0, change = 0;
    //- The daemon's exchange: the patch's mean Robin coefficient of the
    //  last step [W/(m^2 K)], over every rank (0 without the exchange)
    scalar exchangeH = 0;
    //- The link's steps this member has taken its wall temperatures from
    long taken = 0;
    //- Its first evaluation of a time step sends no step: the daemon's
    //  exchange or an acceleration in a transient run whose time steps
    //  iterate (PIMPLE nOuterCorrectors > 1), where that evaluation still
    //  sees the fluid of the step before
    bool defers = false;
    //- OpenFOAM time index of its last evaluation (-1: none yet)
    long seen = -1;
};

//- One domain's link: the connection, the domain handle (this process's part
//  when decomposed), its member patches and the coupling-step bookkeeping.
struct Link
{
    calor_client* client = nullptr;
    calor_domain* domain = nullptr;
    //- The domain's id on the daemon
    std::string id;
    //- The patches coupled to the domain, in the order they were read
    std::vector<Member> members;
    //- The settings every member must share (daemon, domain or scene,
    //  timeout, snapshots), as text, and the first member that gave them
    std::string shared, sharedBy;
    //- Coupling iterations (steps) sent since the start
    long steps = 0;
    //- OpenFOAM time index of the pending tentative step (-1: none)
    long timeIndex = -1;
    //- OpenFOAM time index of a time step whose first evaluation deferred
    //  its step and that has sent none since (-1: none), and its step [s]
    long owed = -1;
    scalar owedDt = 0;
    //- OpenFOAM time index, time [s] and iteration within it of the last
    //  step sent (the log's)
    long stepIndex = -1;
    scalar stepTime = 0;
    int stepIteration = 0;
    //- Coupling iterations (tentative steps) in the current time step
    int iterations = 0;
    //- Accelerated: the daemon said the last iteration converged
    bool converged = false;
    //- Evaluations that sent no step (the tolerance met), since the start
    long skipped = 0;
    //- OpenFOAM time index of the last snapshot (-1: none)
    long snapshotIndex = -1;
    //- Wall time of the last step's call [s]
    double roundTrip = 0;

    //- The member for (region, patch), or nullptr
    Member* member(const fvMesh& mesh, const word& patch);
};

//- The link named `key` (daemon and domain), made empty on first use.
Link& link(const std::string& key);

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
