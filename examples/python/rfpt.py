#!/usr/bin/env python3
"""The Robust Fixed Point Transformation controller (per coordinate) as your own Python
controller: a law with its own state across ticks.

The iterated quantity is the deformed desired acceleration r, fed to the rough inverse model:

    r_k = (r_(k-1) + K) (1 + B tanh(A (f - a_des))) - K      (paper eq. 14)

where f is the acceleration the plant realised in response to r_(k-1); during the start-up
cycles r = a_des. A, B, K and the start-up cycles come from the scenario's
``[controller.rfpt]``. With a scenario whose law is ``rfpt``, the deformed acceleration, the
response and the map's contraction factor go into the recording under that law's names.

    rig run configs/paper/rfpt-disturbed.toml --controller external
    python3 examples/python/rfpt.py --config FILE --namespace NS
"""

import argparse
import math

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

import hilrig

# `status` bit of a state whose drive reports no acceleration (qdd_measured is 0).
NO_ACCELERATION = 1 << 5


class Rfpt:
    def __init__(self, a: float, b: float, k: float, startup_cycles: int, period: float):
        self.a, self.b, self.k = a, b, k
        self.startup_cycles = startup_cycles
        self.period = period
        self.r_prev = [0.0, 0.0]
        self.r_before = [0.0, 0.0]
        self.response_prev = [0.0, 0.0]
        self.slope = [0.0, 0.0]
        self.qd_prev = None
        self.cycles = 0

    def response(self, s: hilrig.State):
        """The acceleration realised over the last interval."""
        if s.status & NO_ACCELERATION:
            prev = self.qd_prev or s.qd_measured
            f = [(s.qd_measured[i] - prev[i]) / self.period for i in range(2)]
        else:
            f = list(s.qdd_measured)
        self.qd_prev = s.qd_measured
        return f

    def __call__(self, s: hilrig.State):
        f = self.response(s)
        if not s.enabled:
            # The drives are being enabled (or reset after a fault): start afresh.
            self.__init__(self.a, self.b, self.k, self.startup_cycles, self.period)
            return (0.0, 0.0), [0.0] * 6
        a_des = s.qdd_desired
        startup = self.cycles < self.startup_cycles
        if startup:
            r = list(a_des)
        else:
            r = [
                (self.r_prev[i] + self.k) * (1.0 + self.b * math.tanh(self.a * (f[i] - a_des[i])))
                - self.k
                for i in range(2)
            ]
        contraction = [0.0, 0.0]
        for i in range(2):
            dr = self.r_prev[i] - self.r_before[i]
            if self.cycles >= 2 and abs(dr) > 1e-9:
                self.slope[i] = (f[i] - self.response_prev[i]) / dr
            th = math.tanh(self.a * (f[i] - a_des[i]))
            contraction[i] = 1.0 + (self.r_prev[i] + self.k) * self.a * self.b * (1.0 - th * th) * self.slope[i]
        self.r_before, self.response_prev, self.r_prev = self.r_prev, f, r
        self.cycles += 1
        force = s.model.inverse_dynamics(s.q_measured, s.qd_measured, (r[0], r[1]))
        return force, r + f + contraction


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="the scenario file the rig runs")
    parser.add_argument("--namespace", default="default", help="the rig's namespace")
    args = parser.parse_args()
    with open(args.config, "rb") as f:
        scenario = tomllib.load(f)
    controller = scenario.get("controller", {})
    p = controller.get("rfpt", {})
    law = Rfpt(
        a=p.get("a", 1e-3),
        b=p.get("b", 0.8),
        k=p.get("k", -2000.0),
        startup_cycles=p.get("startup-cycles", 10),
        period=scenario.get("period", 1e-3),
    )
    if controller.get("law", "rfpt") == "rfpt":
        names = ["qdd_deformed", "response", "contraction"]
        step = law
    else:
        # Another law's scenario: its diagnostics have other names; send none.
        names = []
        step = lambda s: law(s)[0]  # noqa: E731
    answered = hilrig.run(step, config=args.config, namespace=args.namespace, diagnostics=names)
    print(f"rfpt.py: answered {answered} states")


if __name__ == "__main__":
    main()
