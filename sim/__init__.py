"""engine_gimbal.sim: MuJoCo plus the hydraulic ODE plus the controller, from files to outputs.

The folders follow the main job's data flow; a layer imports only the layers above it in this list
(tests/test_layering.py checks it):

    errors, io, paper, signals, config   shared: errors and exit codes, atomic writes, the paper's numbers
    params, executor, overlay            (data only), the signal and channel catalogue, the TOML config,
                                         the parameter registry, where jobs run (local or Dask), the text
                                         of a configuration overlay
    plant/        mjcf (load the MJCF, named look-ups, replicate engines) . load (thrust and bearing
                  friction) . statics (the rest point under load) . setup (model + config + preset ->
                  Setup, resolved once; plant constants)
    sizing/       budget (capability, hinge-moment budget, demand, margins) . basis (read off a setup)
    linear/       statespace (StateSpace, poles, zeros, modes) . linearize (MuJoCo + hydraulics at rest)
                  . loop (the sampled loop closed by the controller's linear response) . balance (the loop
                  linearized at an amplitude: describing functions, harmonic balance) . limitcycle
                  (limit cycles of the balanced loop) . stability (the sampled loop's poles) . loopgain (the loop gain from any source) . margins
                  (gain, phase, delay, modulus, disk) . operating (operating points and the loop at each)
                  . export (state space to .npz / .mat)
    calibration/  design (EngineDesign -> MJCF text) . calibrate (fit the structure to Tables 3 and 4)
    timedomain/   cosim (the co-simulation: force -> mj_step -> hydraulics; recorders) . measures (the
                  run's Envelope, time at each limit, settling, overshoot, sine tracking) . sources .
                  supply . scenarios . tables (the time-series CSV) . batch (instances as data, run by
                  the numpy loop or the kernel) . compiled/ (the numba kernel: lanes, slot reuse, cache)
    frequency/    response (FrequencyResponse) . tables (CSV, tolerances, amplitude schedules) . features
                  (extrema, resonances, bandwidth) . sweep (job -> context -> instances -> channels) . compare
                  . accuracy (linear twins against the simulation; the best fixed gain) . injection (the
                  refined current-injection sweep) . spec (specifications and their check) . rig (a
                  measured stepped-sine record through the sweep's estimator)
    ident/        ratfit (rational fits) . search (the full factor search) . selection (which extra
                  zeros the data support: F-tests) . identify (paper Sec. 4) . composite (Eq. 29-32)
    fit/          free (free parameters and bounds) . data (the measured response, held-out frequencies) .
                  model (the setup with free values: balanced loop, simulated sweeps) . estimate (weighted
                  least squares, standard errors, identifiability) . record . overlay . roundtrip
    robust/       tolerances (the tolerance file: a distribution or corners per registered parameter) .
                  design (scrambled Sobol replicates, Saltelli, corners) . evaluate (one sample by the
                  linear route, the balanced loop or simulated sweeps) . statistics . summary . study
                  (the run folder: rows as samples finish, resumed after an interruption)
    tune/         space (free parameters, bounds, added structure) . objective (a candidate's scalar margin
                  on the balanced loop under minimum margins and a stable sampled loop) . search
                  (differential evolution and a compass polish on the executor) . verify (simulated
                  sweeps of start and tuned) . record (the tuned overlay, tune.json's parts)
    output/       run (the run record: run.json's schema) . records (results -> records) . report . fit .
                  sizing (a run folder's sizing) . margins (margins as table rows) . tune (a tuning run as text) .
                  timeview (what the time plot shows: traces, guides, zoom) . folder (a run folder from
                  its record) . plots/ (axes, bode, timeplot, identify, sizing, figures, margins, spec, tune) . recording/ (Rerun:
                  stream, series, scene, bode, layout)
    cli/          one module per `gimbal` subcommand; scripts (the figure scripts' command line)

The main job, `gimbal sweep`: config + model -> plant.setup.load_setup -> frequency.sweep.resolve
(linearized plant and settling time, once) -> run_sweep (instances through timedomain.batch on the
compiled kernel, spread by the executor; the balanced and small-signal twins) -> output.records
-> output.folder (CSV, bode.png, optional recording, run.json last).
"""
