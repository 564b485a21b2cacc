"""Dynamic identification of a serial arm: the joint-torque regressor, its
base parameters, estimation from measured data, excitation trajectories,
a simulated identification of the KR 6, and the model file written from an
identification.

    regressor   Y(q, qd, qdd) with tau = Y pi (ten standard parameters per link,
                four drive parameters per joint), as named intermediates
    evaluate    named intermediates evaluated in numpy (vectorised) or exactly
    chain       a kr6gen model file's arm as a Serial chain
    base        the base parameters: numeric QR, exact verification, the
                regrouping map, the base regressor Y_b
    estimate    weighted least squares, standard deviations, physical
                consistency (log-Cholesky), the path from q and tau alone
    excitation  finite Fourier series inside the joint, speed and
                acceleration limits, optimised for cond(Y_b)
    simulate    the KR 6 identified from simulated noisy measurements
    writer      an identified model as a model file
    cli         `kr6gen identify`
    bench       evaluation times and operation counts
"""
