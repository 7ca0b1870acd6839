#!/usr/bin/env python3
"""The PD-type controller of the paper (section 4) as your own Python controller:

    a_des = qdd_nominal - 2 lam (qd - qd_nominal) - lam^2 (q - q_nominal)
    Q     = H^(q) a_des + C^(q, qd) qd + g^(q)        (the scenario's rough model)

in the same floating-point operations, in the same order, as the built-in ``pd``: a lockstep
recording made with it is bit-identical to the built-in controller's.

    rig run configs/paper/pd.toml --controller external      # prints --config and --namespace
    python3 examples/python/pd.py --config FILE --namespace NS
"""

import argparse

import hilrig


def step(s: hilrig.State):
    lam = s.lam
    q, qd = s.q_measured, s.qd_measured
    qn, qdn, qddn = s.q_nominal, s.qd_nominal, s.qdd_nominal
    a_des = (
        qddn[0] - 2.0 * lam * (qd[0] - qdn[0]) - lam * lam * (q[0] - qn[0]),
        qddn[1] - 2.0 * lam * (qd[1] - qdn[1]) - lam * lam * (q[1] - qn[1]),
    )
    return s.model.inverse_dynamics(q, qd, a_des)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="the scenario file the rig runs")
    parser.add_argument("--namespace", default="default", help="the rig's namespace")
    args = parser.parse_args()
    answered = hilrig.run(step, config=args.config, namespace=args.namespace)
    print(f"pd.py: answered {answered} states")


if __name__ == "__main__":
    main()
