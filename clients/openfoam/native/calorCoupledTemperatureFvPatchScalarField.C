/*---------------------------------------------------------------------------*\
    calorCoupledTemperature: see the header. Part of the Calor OpenFOAM
    plug-in (GPL-3.0-or-later, see COPYING).
\*---------------------------------------------------------------------------*/

#include "calorCoupledTemperatureFvPatchScalarField.H"
#include "addToRunTimeSelectionTable.H"
#include "fvPatchFieldMapper.H"
#include "volFields.H"
#include "Time.H"
#include "Pstream.H"
#include "Switch.H"

#include "calorLink.H"

#include <cctype>
#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

namespace
{

//- Stops the run with the cause: every error of the coupling is fatal, so
//  that OpenFOAM never waits on a daemon that will not answer.
[[noreturn]] void fail(const Foam::word& patch, const std::string& what)
{
    FatalErrorInFunction
        << "calorCoupledTemperature on patch " << patch << ": " << what.c_str()
        << Foam::exit(Foam::FatalError);
    std::abort(); // not reached: exit(FatalError) does not return
}

//- PIMPLE's outer correctors of a region: the larger of its own
//  (system/<region>/fvSolution) and the case's (system/fvSolution, where
//  chtMultiRegionFoam reads them); 1 without PIMPLE.
Foam::label outerCorrectors(const Foam::fvMesh& mesh)
{
    using namespace Foam;
    auto of = [](const dictionary& d)
    {
        return d.found("PIMPLE") ? d.subDict("PIMPLE").lookupOrDefault<label>("nOuterCorrectors", 1) : label(1);
    };
    const Time& time = mesh.time();
    const IOdictionary top
    (
        IOobject("fvSolution", time.system(), time, IOobject::READ_IF_PRESENT, IOobject::NO_WRITE, false)
    );
    return max(of(mesh.solutionDict()), of(top));
}

} // End anonymous namespace


// * * * * * * * * * * * * * * * * Constructors  * * * * * * * * * * * * * * //

Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const fvPatch& p,
    const DimensionedField<scalar, volMesh>& iF
)
:
    mixedFvPatchScalarField(p, iF),
    settings_()
{
    refValue() = 0;
    refGrad() = 0;
    valueFraction() = 1;
}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const fvPatch& p,
    const DimensionedField<scalar, volMesh>& iF,
    const dictionary& dict
)
:
    mixedFvPatchScalarField(p, iF),
    settings_()
{
    Settings& e = settings_;
    e.daemon = dict.lookupOrDefault<string>("daemon", e.daemon);
    e.scene = dict.lookupOrDefault<fileName>("scene", e.scene);
    e.domainId = dict.lookupOrDefault<string>("domain", e.domainId);
    e.boundary = dict.get<word>("boundary");
    e.exchange = dict.lookupOrDefault<word>("exchange", e.exchange);
    e.kappa = dict.get<scalar>("kappa");
    e.relaxation = dict.lookupOrDefault<scalar>("relaxation", e.relaxation);
    e.acceleration = dict.lookupOrDefault<word>("acceleration", e.acceleration);
    e.reuse = dict.lookupOrDefault<label>("reuse", e.reuse);
    e.timeout = dict.lookupOrDefault<scalar>("timeout", e.timeout);
    e.log = dict.lookupOrDefault<fileName>("log", e.log);
    e.tolerance = dict.lookupOrDefault<scalar>("tolerance", e.tolerance);
    e.every = dict.lookupOrDefault<label>("every", e.every);
    e.snapshots = dict.lookupOrDefault<Switch>("snapshots", Switch(e.snapshots));
    e.snapshot = dict.lookupOrDefault<fileName>("snapshot", e.snapshot);
    // "$VAR" and "~" in the strings, as OpenFOAM expands file names.
    e.daemon.expand();
    e.domainId.expand();
    check(dict);
    fvPatchScalarField::operator=(scalarField("value", dict, p.size()));
    refValue() = *this;
    refGrad() = 0;
    valueFraction() = 1;
}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const calorCoupledTemperatureFvPatchScalarField& ptf,
    const fvPatch& p,
    const DimensionedField<scalar, volMesh>& iF,
    const fvPatchFieldMapper& mapper
)
:
    mixedFvPatchScalarField(ptf, p, iF, mapper),
    settings_(ptf.settings_)
{}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const calorCoupledTemperatureFvPatchScalarField& ptf
)
:
    mixedFvPatchScalarField(ptf),
    settings_(ptf.settings_)
{}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const calorCoupledTemperatureFvPatchScalarField& ptf,
    const DimensionedField<scalar, volMesh>& iF
)
:
    mixedFvPatchScalarField(ptf, iF),
    settings_(ptf.settings_)
{}


// * * * * * * * * * * * * * * * Member Functions  * * * * * * * * * * * * * //

void Foam::calorCoupledTemperatureFvPatchScalarField::check
(
    const dictionary& dict
) const
{
    auto refuse = [&](const char* entry, const std::string& why)
    {
        FatalIOErrorInFunction(dict)
            << "calorCoupledTemperature on patch " << patch().name()
            << ": entry `" << entry << "` " << why.c_str()
            << exit(FatalIOError);
    };
    if (settings_.scene.empty() == settings_.domainId.empty())
    {
        refuse("scene", "or `domain`: give exactly one (a scene file, or a domain the daemon holds)");
    }
    if (settings_.exchange != "robin" && settings_.exchange != "flux" && settings_.exchange != "daemon")
    {
        refuse("exchange", "is `" + settings_.exchange + "`; give robin, flux or daemon");
    }
    if (!(settings_.kappa > 0) || !std::isfinite(settings_.kappa))
    {
        refuse("kappa", "must be a conductivity > 0 [W/(m K)]");
    }
    if (!(settings_.relaxation > 0 && settings_.relaxation <= 1))
    {
        refuse("relaxation", "must be in (0, 1]");
    }
    if (accelerationMethod() < 0)
    {
        refuse("acceleration", "is `" + settings_.acceleration + "`; give none, constant, aitken or iqn-ils");
    }
    if (dict.found("reuse") && !(settings_.reuse >= 0 && settings_.reuse <= 100))
    {
        refuse("reuse", "must be a whole number of time steps in 0-100");
    }
    if (dict.found("reuse") && settings_.acceleration != "iqn-ils")
    {
        refuse("reuse", "is IQN-ILS's: give it with `acceleration iqn-ils`");
    }
    if (accelerationMethod() > 0 && !(settings_.tolerance > 0))
    {
        refuse("tolerance", "must be > 0 [K] with an acceleration: the interface residual at which the daemon "
                            "says a time step's iterations have converged");
    }
    if (!(settings_.timeout > 0) || !std::isfinite(settings_.timeout))
    {
        refuse("timeout", "must be a duration > 0 [s]");
    }
    if (!(settings_.tolerance >= 0) || !std::isfinite(settings_.tolerance))
    {
        refuse("tolerance", "must be a temperature change >= 0 [K]");
    }
    if (settings_.every < 1)
    {
        refuse("every", "must be a whole number of iterations >= 1");
    }
    if (settings_.every > 1 && word(patch().boundaryMesh().mesh().ddtScheme("default")) != "steadyState")
    {
        refuse("every", "> 1 needs a steady solver (ddtSchemes default steadyState): in a transient run one "
                        "step of N deltaT would apply one time step's loads for N");
    }
    if (!settings_.snapshot.empty() && !settings_.domainId.empty())
    {
        refuse("snapshot", "restores a solid built from `scene`; a `domain` the daemon holds is used as it is");
    }
}

int Foam::calorCoupledTemperatureFvPatchScalarField::accelerationMethod() const
{
    const word& a = settings_.acceleration;
    return a == "none" ? CALOR_ACCELERATION_NONE
         : a == "constant" ? CALOR_ACCELERATION_CONSTANT
         : a == "aitken" ? CALOR_ACCELERATION_AITKEN
         : a == "iqn-ils" ? CALOR_ACCELERATION_IQN_ILS
         : -1;
}


std::string Foam::calorCoupledTemperatureFvPatchScalarField::key() const
{
    const Settings& e = settings_;
    return std::string(e.daemon) + "|" + (e.domainId.empty() ? std::string(e.scene) : std::string(e.domainId));
}


std::string Foam::calorCoupledTemperatureFvPatchScalarField::shared() const
{
    const Settings& e = settings_;
    std::ostringstream out;
    out << "timeout " << e.timeout << ", tolerance " << e.tolerance << ", every " << e.every << ", acceleration "
        << e.acceleration << ", reuse " << e.reuse << ", snapshots " << (e.snapshots ? "yes" : "no") << ", snapshot "
        << (e.snapshot.empty() ? std::string("(none)") : std::string(e.snapshot));
    return out.str();
}


std::string Foam::calorCoupledTemperatureFvPatchScalarField::snapshotName(const calor::Link& l) const
{
    const Time& time = db().time();
    // Named by the domain's first patch, alike for every member. Letters,
    // digits, '-', '_' and '.': the daemon's rule for file names.
    std::string out = std::string(time.globalCaseName()) + "-" + std::string(l.members.front().patch) + "-"
                    + std::string(time.timeName()) + ".h5";
    for (char& c : out)
    {
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.')
        {
            c = '_';
        }
    }
    return out;
}


void Foam::calorCoupledTemperatureFvPatchScalarField::gather(calor::Link& l) const
{
    // Every patch of this type on the same field in any region of the run
    // that names this domain, in region and patch order (alike on every
    // rank and in every run).
    const Time& time = db().time();
    const word& field = internalField().name();
    const std::string mine = key();
    wordList regions(time.sortedNames<fvMesh>());
    for (const word& region : regions)
    {
        const fvMesh& mesh = time.lookupObject<fvMesh>(region);
        if (!mesh.foundObject<volScalarField>(field))
        {
            continue;
        }
        const volScalarField& T = mesh.lookupObject<volScalarField>(field);
        forAll(T.boundaryField(), patchi)
        {
            const auto* other = isA<calorCoupledTemperatureFvPatchScalarField>(T.boundaryField()[patchi]);
            if (!other || other->key() != mine)
            {
                continue;
            }
            const Settings& e = other->settings_;
            const std::string who = std::string(region) + "/" + std::string(T.boundaryField()[patchi].patch().name());
            if (l.members.empty())
            {
                l.shared = other->shared();
                l.sharedBy = who;
            }
            else if (other->shared() != l.shared)
            {
                fail(patch().name(), "patch " + who + " couples to the domain of patch " + l.sharedBy
                                         + " with other settings (" + other->shared() + " against " + l.shared
                                         + "): the patches of one domain share timeout, tolerance, every, "
                                         "acceleration, reuse, snapshots and snapshot");
            }
            for (const calor::Member& m : l.members)
            {
                if (m.boundary == std::string(e.boundary))
                {
                    fail(patch().name(), "boundary `" + std::string(e.boundary) + "` of the domain is coupled to "
                                             "patches " + std::string(m.mesh->name()) + "/" + std::string(m.patch)
                                             + " and " + who + ": couple each patch to its own boundary");
                }
            }
            calor::Member m;
            m.mesh = &mesh;
            m.field = field;
            m.patch = T.boundaryField()[patchi].patch().name();
            m.boundary = e.boundary;
            m.flux = e.exchange == "flux" || e.exchange == "daemon";
            m.kappa = e.kappa;
            m.defers = (e.exchange == "daemon" || e.acceleration != "none")
                    && word(mesh.ddtScheme("default")) != "steadyState" && outerCorrectors(mesh) > 1;
            l.members.push_back(m);
        }
    }
    if (!l.member(patch().boundaryMesh().mesh(), patch().name()))
    {
        fail(patch().name(), "field " + std::string(field) + " of this patch is not registered with its region");
    }
}


void Foam::calorCoupledTemperatureFvPatchScalarField::connect(calor::Link& l) const
{
    const Time& time = db().time();
    const word& name = patch().name();
    gather(l);
    calor_status s = calor_connect(settings_.daemon.c_str(), nullptr, nullptr, settings_.timeout, &l.client);
    if (s != CALOR_OK)
    {
        fail(name, "no daemon at " + std::string(settings_.daemon) + ": " + calor::error(l, s, "calor_connect"));
    }
    // The domain: the master creates it from the scene file (or restores
    // the snapshot the field names) and tells every rank its id; or the one
    // named.
    string id(settings_.domainId);
    if (id.empty())
    {
        string problem;
        if (Pstream::master() && !settings_.snapshot.empty())
        {
            // A restart: the solid of the snapshot this time's field
            // names, at the time the run starts from.
            s = calor_domain_restore(l.client, settings_.snapshot.c_str(), CALOR_BACKEND_DEFAULT,
                                     CALOR_PRECISION_DEFAULT, &l.domain);
            calor_domain_info info;
            const scalar start = time.startTime().value();
            const std::string startName(time.timeName(start));
            if (s != CALOR_OK)
            {
                problem = "the run restarts at t = " + startName + " from snapshot " + std::string(settings_.snapshot)
                        + ", which the daemon cannot restore: " + calor::error(l, s, "calor_domain_restore");
            }
            else if ((s = calor_domain_get_info(l.domain, &info)) != CALOR_OK)
            {
                problem = calor::error(l, s, "calor_domain_get_info");
            }
            else if (std::abs(info.committed_time - start) > 1e-3*time.deltaTValue())
            {
                // Write times differ by at least one step: a snapshot
                // within a thousandth of a step is this time's.
                std::ostringstream why;
                why.precision(12);
                why << "the run restarts at t = " << startName << " s but snapshot " << settings_.snapshot
                    << " holds the solid at t = " << info.committed_time
                    << " s: the field and the snapshot are not a pair (restore the snapshot written with this "
                       "time, or start from 0)";
                problem = why.str();
                calor_domain_delete(l.domain, nullptr);
            }
            else
            {
                id = calor_domain_id(l.domain);
            }
        }
        else if (Pstream::master())
        {
            const fileName path = fileName(time.rootPath()/time.globalCaseName()/settings_.scene).expand();
            std::ifstream in(path.c_str());
            std::stringstream text;
            text << in.rdbuf();
            if (!in)
            {
                problem = "cannot read the scene file " + std::string(path);
            }
            else
            {
                s = calor_domain_create(l.client, text.str().c_str(), CALOR_BACKEND_DEFAULT,
                                        CALOR_PRECISION_DEFAULT, &l.domain);
                if (s != CALOR_OK)
                {
                    problem = "the scene " + std::string(path) + " was refused: "
                            + calor::error(l, s, "calor_domain_create");
                }
                else
                {
                    id = calor_domain_id(l.domain);
                }
            }
        }
        Pstream::scatter(problem);
        Pstream::scatter(id);
        if (!problem.empty())
        {
            fail(name, problem);
        }
    }
    if (!l.domain)
    {
        s = calor_domain_open(l.client, id.c_str(), &l.domain);
        if (s != CALOR_OK)
        {
            fail(name, "domain " + std::string(id) + ": " + calor::error(l, s, "calor_domain_open"));
        }
    }
    l.id = id;
    if (Pstream::parRun())
    {
        s = calor_domain_set_part(l.domain, Pstream::myProcNo(), Pstream::nProcs());
        if (s != CALOR_OK)
        {
            fail(name, calor::error(l, s, "calor_domain_set_part"));
        }
    }
    // The daemon accelerates every member's iterations, or none's.
    if (accelerationMethod() > 0)
    {
        const calor_acceleration a{calor_acceleration_method(accelerationMethod()), settings_.relaxation,
                                   settings_.tolerance, 0.0, int(settings_.reuse), 0.0, 0};
        s = calor_domain_set_acceleration(l.domain, &a);
        if (s != CALOR_OK)
        {
            fail(patch().name(), calor::error(l, s, "calor_domain_set_acceleration"));
        }
    }
    // Each member's faces on this rank (possibly none) as this rank's part
    // of its interface.
    for (calor::Member& m : l.members)
    {
        const fvPatch& p = m.mesh->boundary()[m.patch];
        const size_t n = p.size();
        const vectorField& cf = p.Cf();
        const scalarField& sf = p.magSf();
        std::vector<double> centres(3*n), areas(n);
        for (size_t f = 0; f < n; ++f)
        {
            for (int k = 0; k < 3; ++k)
            {
                centres[3*f + k] = cf[f][k];
            }
            areas[f] = sf[f];
        }
        // The daemon's exchange: the patch's mean near-wall conductance
        // kappa deltaCoeff as the flow's h until the daemon has measured it
        // (an upper bound of the flow's response: stable). Over every rank,
        // so that every part registers the same.
        if (settings_.exchange == "daemon")
        {
            const scalarField& dc = p.deltaCoeffs();
            scalar ka = 0, a = 0;
            for (size_t f = 0; f < n; ++f)
            {
                ka += settings_.kappa*dc[f]*sf[f];
                a += sf[f];
            }
            reduce(ka, sumOp<scalar>());
            reduce(a, sumOp<scalar>());
            s = calor_domain_set_exchange(l.domain, CALOR_EXCHANGE_ROBIN, ka/a);
            if (s != CALOR_OK)
            {
                fail(m.patch, calor::error(l, s, "calor_domain_set_exchange"));
            }
        }
        calor_interface_quality q;
        s = calor_register_interface(l.domain, m.boundary.c_str(), centres.data(), areas.data(), n, 0.0, 0, &q);
        if (s != CALOR_OK)
        {
            fail(m.patch, "boundary `" + m.boundary + "` of domain " + std::string(id) + ": "
                              + calor::error(l, s, "calor_register_interface"));
        }
        if (std::abs(q.area_mismatch) > 0.01)
        {
            std::ostringstream why;
            why << "the patch's faces cover " << q.face_area << " m^2 and Calor's boundary `" << m.boundary << "` "
                << q.solid_area << " m^2 (" << 100*q.area_mismatch
                << " %, more than 1 %): the meshes do not describe the same wall";
            fail(m.patch, why.str());
        }
        m.faces = n;
        m.a.assign(n, 0.0);
        m.b.assign(n, 0.0);
        m.tw.assign(n, 0.0);
        Info<< "calorCoupledTemperature: patch " << m.patch;
        if (m.mesh->name() != polyMesh::defaultRegion)
        {
            Info<< " of region " << m.mesh->name();
        }
        Info<< " coupled to boundary " << m.boundary.c_str() << " of domain " << id.c_str() << " (" << label(q.faces)
            << " faces in " << label(q.parts) << " part(s), area mismatch " << q.area_mismatch << ")";
        if (!settings_.snapshot.empty())
        {
            Info<< ", restored from snapshot " << settings_.snapshot << " at t = "
                << time.timeName(time.startTime().value());
        }
        Info<< endl;
    }
}


void Foam::calorCoupledTemperatureFvPatchScalarField::step
(
    calor::Link& l,
    const scalar dt,
    const label index,
    const scalar t
) const
{
    std::vector<calor_load> loads;
    // Each member's wall as its field holds it now (this patch's values of
    // this evaluation, another region's of its last), kept for the change
    // the step makes.
    std::vector<scalarField> walls;
    walls.reserve(l.members.size());
    for (calor::Member& m : l.members)
    {
        const fvPatchScalarField& pf =
            m.mesh->lookupObject<volScalarField>(m.field).boundaryField()[m.mesh->boundary().findPatchID(m.patch)];
        walls.emplace_back(pf);
        const scalarField& Tp = walls.back();
        const scalarField Tc(pf.patchInternalField());
        const scalarField& dc = pf.patch().deltaCoeffs();
        for (size_t f = 0; f < m.faces; ++f)
        {
            if (m.flux)
            {
                // Heat flux into the solid: minus the fluid's conduction into the wall.
                m.a[f] = -m.kappa*dc[f]*(Tp[f] - Tc[f]);
            }
            else
            {
                // q = h (T_ref - T_wall): the wall cell's conductance and temperature.
                m.a[f] = m.kappa*dc[f];
                m.b[f] = Tc[f];
            }
            if (!std::isfinite(m.a[f]) || !std::isfinite(m.b[f]))
            {
                std::ostringstream why;
                why << "the load of face " << f << " is not finite (T_wall " << Tp[f] << ", T_cell " << Tc[f]
                    << "): the fluid solution diverged";
                fail(m.patch, why.str());
            }
        }
        loads.push_back(m.flux
            ? calor_load{m.boundary.c_str(), CALOR_LOAD_FLUX, m.faces, m.a.data(), nullptr, nullptr, m.tw.data()}
            : calor_load{m.boundary.c_str(), CALOR_LOAD_ROBIN, m.faces, nullptr, m.a.data(), m.b.data(), m.tw.data()});
    }
    calor_step_options options{1, nullptr, 0, 0.0, 0.0};
    calor_step_result r;
    const auto sent = std::chrono::steady_clock::now();
    calor_status s = calor_step(l.domain, dt, loads.data(), loads.size(), &options, &r);
    l.roundTrip = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
    if (s != CALOR_OK)
    {
        fail(patch().name(), calor::error(l, s, "calor_step"));
    }
    l.timeIndex = index;
    l.owed = -1;
    l.stepIndex = index;
    l.stepTime = t;
    l.stepIteration = l.iterations;
    ++l.iterations;
    ++l.steps;
    // Each member's heat rate from the wall into the fluid under these
    // loads [W] and the change of its wall temperature [K], over every
    // rank (every rank steps at the same evaluations, members in order).
    for (size_t k = 0; k < l.members.size(); ++k)
    {
        calor::Member& m = l.members[k];
        const scalarField& sf = m.mesh->boundary()[m.patch].magSf();
        const scalarField& Tp = walls[k];
        m.heat = 0;
        m.change = 0;
        for (size_t f = 0; f < m.faces; ++f)
        {
            const double q = m.flux ? -m.a[f] : m.a[f]*(m.tw[f] - m.b[f]);
            m.heat += q*sf[f];
            m.change = max(m.change, mag(m.tw[f] - Tp[f]));
        }
        reduce(m.heat, sumOp<scalar>());
        reduce(m.change, maxOp<scalar>());
    }
    // Accelerated: the daemon's residual and verdict, over the whole
    // interfaces (alike on every rank).
    if (accelerationMethod() > 0)
    {
        calor_convergence all{};
        s = calor_step_convergence(l.domain, nullptr, &all);
        if (s != CALOR_OK)
        {
            fail(patch().name(), calor::error(l, s, "calor_step_convergence"));
        }
        l.converged = all.converged != 0;
        for (calor::Member& m : l.members)
        {
            calor_convergence c{};
            if (calor_step_convergence(l.domain, m.boundary.c_str(), &c) == CALOR_OK)
            {
                m.change = c.residual;
            }
        }
    }
    // The daemon's exchange: each member's mean coefficient, for the log.
    if (settings_.exchange == "daemon")
    {
        for (calor::Member& m : l.members)
        {
            const scalarField& sf = m.mesh->boundary()[m.patch].magSf();
            std::vector<double> h(m.faces, 0.0);
            scalar ha = 0, a = 0;
            if (calor_step_exchange_h(l.domain, m.boundary.c_str(), h.data(), m.faces) == CALOR_OK)
            {
                for (size_t f = 0; f < m.faces; ++f)
                {
                    ha += h[f]*sf[f];
                    a += sf[f];
                }
            }
            reduce(ha, sumOp<scalar>());
            reduce(a, sumOp<scalar>());
            m.exchangeH = a > 0 ? ha/a : 0;
        }
    }
}


void Foam::calorCoupledTemperatureFvPatchScalarField::commit(calor::Link& l) const
{
    calor_status s = calor_commit(l.domain);
    if (s != CALOR_OK)
    {
        fail(patch().name(), calor::error(l, s, "calor_commit"));
    }
    l.timeIndex = -1;
    l.iterations = 0;
    l.converged = false;
}


void Foam::calorCoupledTemperatureFvPatchScalarField::settle(calor::Link& l) const
{
    const Time& time = db().time();
    // Its end time: this one, or one step back when a later step owes it.
    const scalar t = l.owed == time.timeIndex() ? time.value() : time.value() - time.deltaTValue();
    step(l, l.owedDt, l.owed, t);
    commit(l);
}


void Foam::calorCoupledTemperatureFvPatchScalarField::updateCoeffs()
{
    if (updated())
    {
        return;
    }
    const Time& time = db().time();
    calor::Link& l = calor::link(key());
    if (!l.domain)
    {
        connect(l);
    }
    calor::Member* m = l.member(patch().boundaryMesh().mesh(), patch().name());
    if (!m)
    {
        fail(patch().name(), "this patch was not among the domain's patches when its coupling started");
    }

    const label now = time.timeIndex();
    // A new time step commits the last one's iterations, or sends and
    // commits the step it owes.
    if (l.timeIndex >= 0 && l.timeIndex != now)
    {
        commit(l);
    }
    if (l.owed >= 0 && l.owed != now)
    {
        settle(l);
    }
    const bool first = m->seen != now;
    m->seen = now;
    // This patch has taken the last step's wall already (or none was
    // sent): a new coupling iteration, with every member's loads, unless
    // the last iteration of this time step moved the wall less than the
    // tolerance (alike on every rank: the change is reduced).
    // A steady solver with `every` N exchanges at its 1st, (N+1)th, ...
    // iteration, a step of N pseudo time steps; in between the wall stays.
    const label every = settings_.every;
    const bool exchanging = every == 1 || (time.timeIndex() - time.startTimeIndex() - 1) % every == 0;
    if (first && m->defers)
    {
        // The fluid has not been solved in this time step yet (the walls
        // stay, or are those of the step just settled).
        if (l.timeIndex != now)
        {
            l.owed = now;
            l.owedDt = every*time.deltaTValue();
        }
    }
    else if (m->taken == l.steps && exchanging)
    {
        scalar change = 0;
        for (const calor::Member& o : l.members)
        {
            change = max(change, o.change);
        }
        const bool converged = l.iterations > 0
            && (accelerationMethod() > 0 ? l.converged : settings_.tolerance > 0 && change < settings_.tolerance);
        if (!converged)
        {
            step(l, every*time.deltaTValue(), now, time.value());
        }
        else
        {
            ++l.skipped;
        }
    }
    const bool fresh = m->taken != l.steps;
    m->taken = l.steps;
    if (fresh)
    {
        const scalarField Tp(*this);
        // Accelerated, the daemon has relaxed the wall already.
        const scalar omega = accelerationMethod() > 0 ? 1 : settings_.relaxation;
        for (size_t f = 0; f < m->faces; ++f)
        {
            refValue()[f] = omega*m->tw[f] + (1 - omega)*Tp[f];
        }
    }
    if (fresh && !settings_.log.empty() && Pstream::master())
    {
        const fileName path = fileName(time.rootPath()/time.globalCaseName()/settings_.log).expand();
        const bool header = !isFile(path);
        std::ofstream out(path.c_str(), std::ios::app);
        if (header)
        {
            out << "exchange,step,time,iteration,wait_s,calor_s,residual_K,omega,plate_heat_W,patch,exchange_h\n";
        }
        out.precision(9);
        out << l.steps - 1 << ',' << l.stepIndex << ',' << l.stepTime << ',' << l.stepIteration << ",0,"
            << l.roundTrip << ',' << m->change << ',' << settings_.relaxation << ',' << m->heat << ','
            << patch().name() << ',' << m->exchangeH << '\n';
    }
    refGrad() = 0;
    valueFraction() = 1;

    mixedFvPatchScalarField::updateCoeffs();
}


void Foam::calorCoupledTemperatureFvPatchScalarField::write(Ostream& os) const
{
    // At a write time the step is over: commit it, so that what OpenFOAM
    // writes and what Calor holds are the same time.
    calor::Link* l = calor::find(key());
    const Time& time = db().time();
    const bool writing = l && l->domain && time.writeTime();
    if (writing && l->timeIndex >= 0)
    {
        commit(*l);
    }
    if (writing && l->owed >= 0)
    {
        settle(*l);
    }
    // The committed solid of this write time, once (the field may be
    // written more than once), by the master: every rank's part of the
    // commit is applied once the master's commit has answered.
    std::string snapshot;
    if (writing && settings_.snapshots)
    {
        snapshot = snapshotName(*l);
        if (l->snapshotIndex != time.timeIndex() && Pstream::master())
        {
            double t = 0;
            calor_status s = calor_snapshot(l->domain, snapshot.c_str(), &t, nullptr);
            if (s != CALOR_OK)
            {
                fail(patch().name(), "snapshot " + snapshot + " at t = " + std::string(time.timeName()) + ": "
                                   + calor::error(*l, s, "calor_snapshot")
                                   + " (start the daemon with --state-dir, or set `snapshots no`)");
            }
        }
        l->snapshotIndex = time.timeIndex();
    }
    fvPatchScalarField::write(os);
    os.writeEntry("daemon", settings_.daemon);
    if (!settings_.scene.empty())
    {
        os.writeEntry("scene", settings_.scene);
    }
    if (!settings_.domainId.empty())
    {
        os.writeEntry("domain", settings_.domainId);
    }
    os.writeEntry("boundary", settings_.boundary);
    os.writeEntry("exchange", settings_.exchange);
    os.writeEntry("kappa", settings_.kappa);
    os.writeEntry("relaxation", settings_.relaxation);
    os.writeEntry("acceleration", settings_.acceleration);
    if (settings_.reuse >= 0)
    {
        os.writeEntry("reuse", settings_.reuse);
    }
    os.writeEntry("timeout", settings_.timeout);
    os.writeEntry("tolerance", settings_.tolerance);
    os.writeEntry("every", settings_.every);
    if (!settings_.log.empty())
    {
        os.writeEntry("log", settings_.log);
    }
    os.writeEntry("snapshots", Switch(settings_.snapshots));
    if (!snapshot.empty())
    {
        os.writeEntry("snapshot", fileName(snapshot));
    }
    writeEntry("value", os);
}


namespace Foam
{
    makePatchTypeField
    (
        fvPatchScalarField,
        calorCoupledTemperatureFvPatchScalarField
    );
}
