"""Fuzz both receive loops with >= 10^5 bad cases each (replays, truncation, bit flips,
wrong ids/fingerprints, NaN/inf, out-of-range values, random bytes).

    .venv/bin/python bench/fuzz_protocol.py [--cases N] [--seed S]

Every bad case must be rejected and counted under the right counter, no exception
may escape, and the good messages interleaved with them must all be applied.
"""

from __future__ import annotations

import argparse

from gesture_teleop.tools.fuzz import fuzz_can, fuzz_lcm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    ok = True
    for fuzz in (fuzz_lcm, fuzz_can):
        report = fuzz(args.cases, seed=args.seed)
        ok &= report.ok
        categories = ", ".join(f"{k} {v}" for k, v in sorted(report.by_category.items()))
        print(
            f"{report.wire}: {report.cases} cases in {report.seconds:.1f} s "
            f"({report.cases / report.seconds:,.0f}/s); misfiled {report.misfiled}, "
            f"bad accepted {report.accepted_bad}, escaped {report.escaped}, "
            f"good {report.good_sent - report.good_lost}/{report.good_sent} applied"
        )
        print(f"  categories: {categories}")
        if report.first_problem:
            print(f"  first problem: {report.first_problem}")
    print("fuzz:", "OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
