/*---------------------------------------------------------------------------*\
Class
    Foam::calorCoupledTemperatureFvPatchScalarField

Description
    A fluid wall temperature coupled to a solid held by Calor's coupling
    service (docs/openfoam.md in the Calor repository). Part of the Calor
    OpenFOAM plug-in (GPL-3.0-or-later, see COPYING).

    Every evaluation of the patch (updateCoeffs) sends the wall's heat load
    to Calor as a tentative step of the OpenFOAM time step and sets the
    wall temperature Calor answers (valueFraction 1). Several patches, of
    one region or several, may couple to boundaries of one domain (the same
    daemon and scene, or domain): the domain then steps once per coupling
    iteration with the loads of all of them (calorLink.H). Evaluations within one
    time step (PIMPLE outer correctors, chtMultiRegionFoam's energyCoupling
    loop) are coupling iterations of that step; the step is committed when
    the next time step begins, at a write time, and at exit. With the
    daemon's exchange or an acceleration, where a transient run's time
    steps iterate (PIMPLE nOuterCorrectors > 1), the first evaluation of a
    time step sends no step: the fluid there is still that of the step
    before, so its loads would pair the walls of this step with the fluid
    of the last one, and the daemon measures (exchange) and models
    (acceleration) the fluid's response from those pairs. The walls stay as
    the step before left them until the fluid has been solved once (without
    either, that first step is kept: a predictor, the solid advanced with
    the loads of the step before); a time step
    whose later evaluations sent nothing either (outer correctors cut short
    by residualControl) sends its step at the next evaluation or write
    time, with the loads the fluid ended it with. In a decomposed
    run every rank sends its own faces as one part of a partitioned
    interface: no rank gathers the patch.

    At every write time the committed solid is snapshotted into the
    daemon's state folder as <case>-<patch>-<time>.h5, and the written field
    names it (`snapshot`). A run restarted from that time (startFrom
    latestTime) restores the snapshot its field names instead of building
    the solid from the scene, and refuses a snapshot whose time is not the
    run's start time, naming both.

Usage
    \verbatim
    wall
    {
        type        calorCoupledTemperature;
        daemon      "127.0.0.1:50051";  // calor serve's address ($VAR expanded)
        scene       "solid.toml";       // a scene file (case-relative), or:
        // domain   "d0123456789ab";     // a domain the daemon holds
        boundary    interface;          // the scene's `coupled` boundary
        exchange    robin;              // robin (h = kappa deltaCoeff, T_ref
                                        // = the cell's T), flux
                                        // (q = -kappa snGrad T) or daemon
                                        // (the flux, answered with the
                                        // daemon's Robin coefficient)
        kappa       0.0262;             // fluid conductivity [W/(m K)], > 0
        relaxation  1;                  // omega of the wall T set, (0, 1]
                                        // (with acceleration: the daemon's)
        acceleration none;              // none, constant, aitken or iqn-ils:
                                        // the daemon accelerates the
                                        // iterations of each time step and
                                        // says when they have converged
        reuse       8;                  // iqn-ils: earlier time steps whose
                                        // iterations it reuses, 0-100
                                        // (default: the daemon's, 8)
        timeout     60;                 // each call's deadline [s], > 0
        log         "calor-exchanges.csv"; // optional, case-relative: one
                                        // row per coupling iteration
        every       1;                  // steady solvers: a coupling step
                                        // every N iterations, of N deltaT
        tolerance   0;                  // [K], >= 0: once an iteration moved
                                        // the wall less, no more steps in
                                        // this time step (0: never); with
                                        // acceleration (then > 0): once the
                                        // daemon's interface residual is
                                        // at most this
        snapshots   yes;                // a snapshot at every write time
                                        // (the daemon needs --state-dir)
        // snapshot "case-wall-0.5.h5"; // written by the plug-in: the
                                        // snapshot a restart restores
        value       uniform 300;
    }
    \endverbatim

\*---------------------------------------------------------------------------*/

#ifndef calorCoupledTemperatureFvPatchScalarField_H
#define calorCoupledTemperatureFvPatchScalarField_H

#include "mixedFvPatchFields.H"

namespace Foam
{

namespace calor
{
struct Link;
}

class calorCoupledTemperatureFvPatchScalarField
:
    public mixedFvPatchScalarField
{
    //- The entries (see Usage), copied whole with the condition
    struct Settings
    {
        string daemon = "127.0.0.1:50051";
        fileName scene;
        string domainId;
        word boundary;
        word exchange = "robin";
        scalar kappa = -1;
        scalar relaxation = 1;
        word acceleration = "none";
        label reuse = -1;
        scalar timeout = 60;
        fileName log;
        scalar tolerance = 0;
        label every = 1;
        bool snapshots = true;
        //- The snapshot to restore (read from a written time's field)
        fileName snapshot;
    };

        Settings settings_;

    //- Checks the entries (FatalIOError naming the entry)
    void check(const dictionary& dict) const;

    //- The acceleration entry as calor.h's calor_acceleration_method, -1
    //  when it names none
    int accelerationMethod() const;

    //- The name of this condition's link to Calor: daemon and domain (or
    //  scene). Patches with the same key couple to one domain.
    std::string key() const;

    //- The settings every patch of one domain must share, as text
    std::string shared() const;

    //- The snapshot's name for the time being written:
    //  <case>-<first patch of the domain>-<time>.h5
    std::string snapshotName(const calor::Link&) const;

    //- Finds every patch of the run (any region) coupled to this domain
    void gather(calor::Link&) const;

    //- Connects, creates or restores the domain, registers every member
    void connect(calor::Link&) const;

    //- One coupling iteration of the domain with every member's loads,
    //  a step of dt [s] of OpenFOAM's time step `index` ending at t [s]
    void step(calor::Link&, scalar dt, label index, scalar t) const;

    //- Commits the pending tentative step
    void commit(calor::Link&) const;

    //- The step a time step owes (see the description): sent and committed
    void settle(calor::Link&) const;

public:

    TypeName("calorCoupledTemperature");

        calorCoupledTemperatureFvPatchScalarField
        (
            const fvPatch&,
            const DimensionedField<scalar, volMesh>&
        );

        calorCoupledTemperatureFvPatchScalarField
        (
            const fvPatch&,
            const DimensionedField<scalar, volMesh>&,
            const dictionary&
        );

        calorCoupledTemperatureFvPatchScalarField
        (
            const calorCoupledTemperatureFvPatchScalarField&,
            const fvPatch&,
            const DimensionedField<scalar, volMesh>&,
            const fvPatchFieldMapper&
        );

        calorCoupledTemperatureFvPatchScalarField
        (
            const calorCoupledTemperatureFvPatchScalarField&
        );

        virtual tmp<fvPatchScalarField> clone() const
        {
            return tmp<fvPatchScalarField>
            (
                new calorCoupledTemperatureFvPatchScalarField(*this)
            );
        }

        calorCoupledTemperatureFvPatchScalarField
        (
            const calorCoupledTemperatureFvPatchScalarField&,
            const DimensionedField<scalar, volMesh>&
        );

        virtual tmp<fvPatchScalarField> clone
        (
            const DimensionedField<scalar, volMesh>& iF
        ) const
        {
            return tmp<fvPatchScalarField>
            (
                new calorCoupledTemperatureFvPatchScalarField(*this, iF)
            );
        }

    // Member Functions

        //- One coupling iteration: loads to Calor, wall temperatures back
        virtual void updateCoeffs();

        //- Writes the entries; at a write time, commits the pending step
        virtual void write(Ostream&) const;
};

} // End namespace Foam

#endif
