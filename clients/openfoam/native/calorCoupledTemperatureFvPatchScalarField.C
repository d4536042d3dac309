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
    e.timeout = dict.lookupOrDefault<scalar>("timeout", e.timeout);
    e.log = dict.lookupOrDefault<fileName>("log", e.log);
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
    if (settings_.exchange != "robin" && settings_.exchange != "flux")
    {
        refuse("exchange", "is `" + settings_.exchange + "`; give robin or flux");
    }
    if (!(settings_.kappa > 0) || !std::isfinite(settings_.kappa))
    {
        refuse("kappa", "must be a conductivity > 0 [W/(m K)]");
    }
    if (!(settings_.relaxation > 0 && settings_.relaxation <= 1))
    {
        refuse("relaxation", "must be in (0, 1]");
    }
    if (!(settings_.timeout > 0) || !std::isfinite(settings_.timeout))
    {
        refuse("timeout", "must be a duration > 0 [s]");
    }
    if (!settings_.snapshot.empty() && !settings_.domainId.empty())
    {
        refuse("snapshot", "restores a solid built from `scene`; a `domain` the daemon holds is used as it is");
    }
}


std::string Foam::calorCoupledTemperatureFvPatchScalarField::snapshotName() const
{
    const Time& time = db().time();
    // Letters, digits, '-', '_' and '.': the daemon's rule for file names.
    std::string out = std::string(time.globalCaseName()) + "-" + std::string(patch().name()) + "-"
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


std::string Foam::calorCoupledTemperatureFvPatchScalarField::key() const
{
    const Settings& e = settings_;
    return std::string(e.daemon) + "|" + (e.domainId.empty() ? std::string(e.scene) : std::string(e.domainId)) + "|"
         + std::string(e.boundary);
}


void Foam::calorCoupledTemperatureFvPatchScalarField::updateCoeffs()
{
    if (updated())
    {
        return;
    }
    const Time& time = db().time();
    const word& name = patch().name();
    bool fresh = false;
    calor::Link& l = calor::link(key(), fresh);
    const size_t n = patch().size();
    if (fresh)
    {
        l.patch = name;
        l.boundary = settings_.boundary;
        calor_status s = calor_connect(settings_.daemon.c_str(), nullptr, nullptr, settings_.timeout, &l.client);
        if (s != CALOR_OK)
        {
            fail(name, "no daemon at " + std::string(settings_.daemon) + ": " + calor::error(l, s, "calor_connect"));
        }
        // The domain: the master creates it from the scene file and tells
        // every rank its id; or the one named.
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
                    problem = "the run restarts at t = " + startName + " from snapshot "
                            + std::string(settings_.snapshot) + ", which the daemon cannot restore: "
                            + calor::error(l, s, "calor_domain_restore");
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
        // This rank's faces (possibly none) as its part of the interface.
        const vectorField& cf = patch().Cf();
        const scalarField& sf = patch().magSf();
        std::vector<double> centres(3*n), areas(n);
        for (size_t f = 0; f < n; ++f)
        {
            for (int k = 0; k < 3; ++k)
            {
                centres[3*f + k] = cf[f][k];
            }
            areas[f] = sf[f];
        }
        calor_interface_quality q;
        s = calor_register_interface(l.domain, settings_.boundary.c_str(), centres.data(), areas.data(), n, 0.0, 0, &q);
        if (s != CALOR_OK)
        {
            fail(name, "boundary `" + std::string(settings_.boundary) + "` of domain " + std::string(id) + ": "
                     + calor::error(l, s, "calor_register_interface"));
        }
        if (std::abs(q.area_mismatch) > 0.01)
        {
            std::ostringstream why;
            why << "the patch's faces cover " << q.face_area << " m^2 and Calor's boundary `" << settings_.boundary
                << "` " << q.solid_area << " m^2 (" << 100*q.area_mismatch
                << " %, more than 1 %): the meshes do not describe the same wall";
            fail(name, why.str());
        }
        l.faces = n;
        Info<< "calorCoupledTemperature: patch " << name << " coupled to boundary " << settings_.boundary
            << " of domain " << id.c_str() << " (" << label(q.faces) << " faces in " << label(q.parts)
            << " part(s), area mismatch " << q.area_mismatch << ")";
        if (!settings_.snapshot.empty())
        {
            Info<< ", restored from snapshot " << settings_.snapshot << " at t = "
                << time.timeName(time.startTime().value());
        }
        Info<< endl;
    }
    else if (l.patch != name)
    {
        fail(name, "boundary `" + std::string(settings_.boundary) + "` of this domain is coupled to patch " + l.patch
                 + " already: couple each patch to its own boundary");
    }

    // A new time step commits the last one's iterations.
    if (l.timeIndex >= 0 && l.timeIndex != time.timeIndex())
    {
        calor_status s = calor_commit(l.domain);
        if (s != CALOR_OK)
        {
            fail(name, calor::error(l, s, "calor_commit"));
        }
        l.iterations = 0;
    }

    const scalarField Tp(*this);
    const scalarField Tc(patchInternalField());
    const scalarField& dc = patch().deltaCoeffs();
    std::vector<double> a(n), b(n), tw(n);
    calor_load load{settings_.boundary.c_str(), CALOR_LOAD_ROBIN, n, nullptr, a.data(), b.data(), tw.data()};
    if (settings_.exchange == "flux")
    {
        // Heat flux into the solid: minus the fluid's conduction into the wall.
        for (size_t f = 0; f < n; ++f)
        {
            a[f] = -settings_.kappa*dc[f]*(Tp[f] - Tc[f]);
        }
        load = calor_load{settings_.boundary.c_str(), CALOR_LOAD_FLUX, n, a.data(), nullptr, nullptr, tw.data()};
    }
    else
    {
        // q = h (T_ref - T_wall): the wall cell's conductance and temperature.
        for (size_t f = 0; f < n; ++f)
        {
            a[f] = settings_.kappa*dc[f];
            b[f] = Tc[f];
        }
    }
    for (size_t f = 0; f < n; ++f)
    {
        if (!std::isfinite(a[f]) || (settings_.exchange == "robin" && !std::isfinite(b[f])))
        {
            std::ostringstream why;
            why << "the load of face " << f << " is not finite (T_wall " << Tp[f] << ", T_cell " << Tc[f]
                << "): the fluid solution diverged";
            fail(name, why.str());
        }
    }
    calor_step_options options{1, nullptr, 0, 0.0, 0.0};
    calor_step_result r;
    const auto sent = std::chrono::steady_clock::now();
    calor_status s = calor_step(l.domain, time.deltaTValue(), &load, 1, &options, &r);
    const double roundTrip = std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
    if (s != CALOR_OK)
    {
        fail(name, calor::error(l, s, "calor_step"));
    }
    l.timeIndex = time.timeIndex();
    ++l.iterations;
    // The heat rate from the wall into the fluid under these loads [W], and
    // the change of the wall temperature [K], over every rank.
    scalar heat = 0, change = 0;
    const scalarField& sf = patch().magSf();
    for (size_t f = 0; f < n; ++f)
    {
        const double q = settings_.exchange == "flux" ? -a[f] : a[f]*(tw[f] - b[f]);
        heat += q*sf[f];
        change = max(change, mag(tw[f] - Tp[f]));
        refValue()[f] = settings_.relaxation*tw[f] + (1 - settings_.relaxation)*Tp[f];
    }
    reduce(heat, sumOp<scalar>());
    reduce(change, maxOp<scalar>());
    if (!settings_.log.empty() && Pstream::master())
    {
        const fileName path = fileName(time.rootPath()/time.globalCaseName()/settings_.log).expand();
        const bool fresh = !isFile(path);
        std::ofstream out(path.c_str(), std::ios::app);
        if (fresh)
        {
            out << "exchange,step,time,iteration,wait_s,calor_s,residual_K,omega,plate_heat_W\n";
        }
        out.precision(9);
        out << l.exchanges++ << ',' << time.timeIndex() << ',' << time.value() << ',' << l.iterations - 1
            << ",0," << roundTrip << ',' << change << ',' << settings_.relaxation << ',' << heat << '\n';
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
        calor_status s = calor_commit(l->domain);
        if (s != CALOR_OK)
        {
            fail(patch().name(), calor::error(*l, s, "calor_commit"));
        }
        l->timeIndex = -1;
        l->iterations = 0;
    }
    // The committed solid of this write time, once (the field may be
    // written more than once), by the master: every rank's part of the
    // commit is applied once the master's commit has answered.
    std::string snapshot;
    if (writing && settings_.snapshots)
    {
        snapshot = snapshotName();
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
    os.writeEntry("timeout", settings_.timeout);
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
