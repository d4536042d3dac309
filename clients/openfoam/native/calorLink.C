/*---------------------------------------------------------------------------*\
    calorLink: see calorLink.H. Part of the Calor OpenFOAM plug-in
    (GPL-3.0-or-later, see COPYING).
\*---------------------------------------------------------------------------*/

#include "calorLink.H"

#include <cstdlib>
#include <map>
#include <memory>

namespace Foam
{
namespace calor
{

static std::map<std::string, std::unique_ptr<Link>>& table()
{
    static std::map<std::string, std::unique_ptr<Link>> t;
    return t;
}

std::vector<Link*>& links()
{
    static std::vector<Link*> v;
    return v;
}

Link* find(const std::string& key)
{
    auto it = table().find(key);
    return it == table().end() ? nullptr : it->second.get();
}

Member* Link::member(const fvMesh& mesh, const word& patch)
{
    for (Member& m : members)
    {
        if (m.mesh == &mesh && m.patch == patch)
        {
            return &m;
        }
    }
    return nullptr;
}

Link& link(const std::string& key)
{
    auto& t = table();
    auto it = t.find(key);
    if (it != t.end())
    {
        return *it->second;
    }
    std::unique_ptr<Link> l(new Link());
    Link& out = *l;
    links().push_back(l.get());
    t.emplace(key, std::move(l));
    static bool registered = false;
    if (!registered)
    {
        registered = true;
        std::atexit(commitAll);
    }
    return out;
}

std::string error(const Link& l, calor_status s, const std::string& call)
{
    const char* msg = l.domain
        ? calor_domain_error_message(l.domain)
        : calor_client_error_message(l.client);
    const char* field = l.domain
        ? calor_domain_error_field(l.domain)
        : calor_client_error_field(l.client);
    const char* reason = l.domain
        ? calor_domain_error_reason(l.domain)
        : calor_client_error_reason(l.client);
    std::string out = call + ": " + calor_status_name(s) + ": " + (msg ? msg : "");
    if (field && *field)
    {
        out += std::string(" (field ") + field + ")";
    }
    if (reason && *reason)
    {
        out += std::string(" [") + reason + "]";
    }
    return out;
}

void commitAll()
{
    for (Link* l : links())
    {
        if (l->domain && l->timeIndex >= 0)
        {
            calor_commit(l->domain);
            l->timeIndex = -1;
        }
    }
}

} // End namespace calor
} // End namespace Foam
