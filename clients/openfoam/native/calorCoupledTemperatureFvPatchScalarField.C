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

#include "calorLink.H"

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
    daemon_("127.0.0.1:50051"),
    scene_(),
    domainId_(),
    boundary_(),
    exchange_("robin"),
    kappa_(-1),
    relaxation_(1),
    timeout_(60),
    log_()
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
    daemon_(dict.lookupOrDefault<string>("daemon", "127.0.0.1:50051")),
    scene_(dict.lookupOrDefault<fileName>("scene", fileName())),
    domainId_(dict.lookupOrDefault<string>("domain", string())),
    boundary_(dict.get<word>("boundary")),
    exchange_(dict.lookupOrDefault<word>("exchange", "robin")),
    kappa_(dict.get<scalar>("kappa")),
    relaxation_(dict.lookupOrDefault<scalar>("relaxation", 1)),
    timeout_(dict.lookupOrDefault<scalar>("timeout", 60)),
    log_(dict.lookupOrDefault<fileName>("log", fileName()))
{
    // "$VAR" and "~" in the strings, as OpenFOAM expands file names.
    daemon_.expand();
    domainId_.expand();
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
    daemon_(ptf.daemon_),
    scene_(ptf.scene_),
    domainId_(ptf.domainId_),
    boundary_(ptf.boundary_),
    exchange_(ptf.exchange_),
    kappa_(ptf.kappa_),
    relaxation_(ptf.relaxation_),
    timeout_(ptf.timeout_),
    log_(ptf.log_)
{}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const calorCoupledTemperatureFvPatchScalarField& ptf
)
:
    mixedFvPatchScalarField(ptf),
    daemon_(ptf.daemon_),
    scene_(ptf.scene_),
    domainId_(ptf.domainId_),
    boundary_(ptf.boundary_),
    exchange_(ptf.exchange_),
    kappa_(ptf.kappa_),
    relaxation_(ptf.relaxation_),
    timeout_(ptf.timeout_),
    log_(ptf.log_)
{}


Foam::calorCoupledTemperatureFvPatchScalarField::
calorCoupledTemperatureFvPatchScalarField
(
    const calorCoupledTemperatureFvPatchScalarField& ptf,
    const DimensionedField<scalar, volMesh>& iF
)
:
    mixedFvPatchScalarField(ptf, iF),
    daemon_(ptf.daemon_),
    scene_(ptf.scene_),
    domainId_(ptf.domainId_),
    boundary_(ptf.boundary_),
    exchange_(ptf.exchange_),
    kappa_(ptf.kappa_),
    relaxation_(ptf.relaxation_),
    timeout_(ptf.timeout_),
    log_(ptf.log_)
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
    if (scene_.empty() == domainId_.empty())
    {
        refuse("scene", "or `domain`: give exactly one (a scene file, or a domain the daemon holds)");
    }
    if (exchange_ != "robin" && exchange_ != "flux")
    {
        refuse("exchange", "is `" + exchange_ + "`; give robin or flux");
    }
    if (!(kappa_ > 0) || !std::isfinite(kappa_))
    {
        refuse("kappa", "must be a conductivity > 0 [W/(m K)]");
    }
    if (!(relaxation_ > 0 && relaxation_ <= 1))
    {
        refuse("relaxation", "must be in (0, 1]");
    }
    if (!(timeout_ > 0) || !std::isfinite(timeout_))
    {
        refuse("timeout", "must be a duration > 0 [s]");
    }
}


void Foam::calorCoupledTemperatureFvPatchScalarField::updateCoeffs()
{
    if (updated())
    {
        return;
    }
    const Time& time = db().time();
    const word& name = patch().name();
    const std::string key =
        std::string(daemon_) + "|" + (domainId_.empty() ? std::string(scene_) : std::string(domainId_))
      + "|" + std::string(boundary_);
    bool fresh = false;
    calor::Link& l = calor::link(key, fresh);
    const size_t n = patch().size();
    if (fresh)
    {
        l.patch = name;
        l.boundary = boundary_;
        calor_status s = calor_connect(daemon_.c_str(), nullptr, nullptr, timeout_, &l.client);
        if (s != CALOR_OK)
        {
            fail(name, "no daemon at " + std::string(daemon_) + ": " + calor::error(l, s, "calor_connect"));
        }
        // The domain: the master creates it from the scene file and tells
        // every rank its id; or the one named.
        string id(domainId_);
        if (id.empty())
        {
            string problem;
            if (Pstream::master())
            {
                const fileName path = fileName(time.rootPath()/time.globalCaseName()/scene_).expand();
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
        s = calor_register_interface(l.domain, boundary_.c_str(), centres.data(), areas.data(), n, 0.0, 0, &q);
        if (s != CALOR_OK)
        {
            fail(name, "boundary `" + std::string(boundary_) + "` of domain " + std::string(id) + ": "
                     + calor::error(l, s, "calor_register_interface"));
        }
        if (std::abs(q.area_mismatch) > 0.01)
        {
            std::ostringstream why;
            why << "the patch's faces cover " << q.face_area << " m^2 and Calor's boundary `" << boundary_
                << "` " << q.solid_area << " m^2 (" << 100*q.area_mismatch
                << " %, more than 1 %): the meshes do not describe the same wall";
            fail(name, why.str());
        }
        l.faces = n;
        Info<< "calorCoupledTemperature: patch " << name << " coupled to boundary " << boundary_
            << " of domain " << id.c_str() << " (" << label(q.faces) << " faces in " << label(q.parts)
            << " part(s), area mismatch " << q.area_mismatch << ")" << endl;
    }
    else if (l.patch != name)
    {
        fail(name, "boundary `" + std::string(boundary_) + "` of this domain is coupled to patch " + l.patch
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
    calor_load load{boundary_.c_str(), CALOR_LOAD_ROBIN, n, nullptr, a.data(), b.data(), tw.data()};
    if (exchange_ == "flux")
    {
        // Heat flux into the solid: minus the fluid's conduction into the wall.
        for (size_t f = 0; f < n; ++f)
        {
            a[f] = -kappa_*dc[f]*(Tp[f] - Tc[f]);
        }
        load = calor_load{boundary_.c_str(), CALOR_LOAD_FLUX, n, a.data(), nullptr, nullptr, tw.data()};
    }
    else
    {
        // q = h (T_ref - T_wall): the wall cell's conductance and temperature.
        for (size_t f = 0; f < n; ++f)
        {
            a[f] = kappa_*dc[f];
            b[f] = Tc[f];
        }
    }
    for (size_t f = 0; f < n; ++f)
    {
        if (!std::isfinite(a[f]) || (exchange_ == "robin" && !std::isfinite(b[f])))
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
        const double q = exchange_ == "flux" ? -a[f] : a[f]*(tw[f] - b[f]);
        heat += q*sf[f];
        change = max(change, mag(tw[f] - Tp[f]));
        refValue()[f] = relaxation_*tw[f] + (1 - relaxation_)*Tp[f];
    }
    reduce(heat, sumOp<scalar>());
    reduce(change, maxOp<scalar>());
    if (!log_.empty() && Pstream::master())
    {
        const fileName path = fileName(time.rootPath()/time.globalCaseName()/log_).expand();
        const bool fresh = !isFile(path);
        std::ofstream out(path.c_str(), std::ios::app);
        if (fresh)
        {
            out << "exchange,step,time,iteration,wait_s,calor_s,residual_K,omega,plate_heat_W\n";
        }
        out.precision(9);
        out << l.exchanges++ << ',' << time.timeIndex() << ',' << time.value() << ',' << l.iterations - 1
            << ",0," << roundTrip << ',' << change << ',' << relaxation_ << ',' << heat << '\n';
    }
    refGrad() = 0;
    valueFraction() = 1;

    mixedFvPatchScalarField::updateCoeffs();
}


void Foam::calorCoupledTemperatureFvPatchScalarField::write(Ostream& os) const
{
    // At a write time the step is over: commit it, so that what OpenFOAM
    // writes and what Calor holds are the same time.
    const std::string key =
        std::string(daemon_) + "|" + (domainId_.empty() ? std::string(scene_) : std::string(domainId_))
      + "|" + std::string(boundary_);
    calor::Link* l = calor::find(key);
    if (l && l->domain && l->timeIndex >= 0 && db().time().writeTime())
    {
        calor_status s = calor_commit(l->domain);
        if (s != CALOR_OK)
        {
            fail(patch().name(), calor::error(*l, s, "calor_commit"));
        }
        l->timeIndex = -1;
        l->iterations = 0;
    }
    fvPatchScalarField::write(os);
    os.writeEntry("daemon", daemon_);
    if (!scene_.empty())
    {
        os.writeEntry("scene", scene_);
    }
    if (!domainId_.empty())
    {
        os.writeEntry("domain", domainId_);
    }
    os.writeEntry("boundary", boundary_);
    os.writeEntry("exchange", exchange_);
    os.writeEntry("kappa", kappa_);
    os.writeEntry("relaxation", relaxation_);
    os.writeEntry("timeout", timeout_);
    if (!log_.empty())
    {
        os.writeEntry("log", log_);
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
