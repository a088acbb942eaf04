#!/usr/bin/env python3
"""Set the policy's preference weight SER_W (in [0, 1]) on the running marq autopilot.

SER_W weighs the action-error objective against reaching the goal: 0 flies for the goal only, 1 is
the most conservative (moves where it said it would). The autopilot applies it to the running policy
at once, in flight too. The script sends PARAM_SET (REAL32) and waits for the PARAM_VALUE echo, the
protocol's only acknowledgement: if the echoed value is not the one asked for, the vehicle refused
it (e.g. outside [0, 1]) and the script exits 1 with one line on stderr. With --param it sets any
other REAL32 parameter of the autopilot instead (see README "Ground control").

Example:

    ./set_weight.py 0.8
    ./set_weight.py 0.05 --param ARR_TOL --connect udpin:127.0.0.1:14550
"""

import sys

try:  # Ctrl-C while pymavlink loads is a clean exit too, not a traceback
    import marqlink
except KeyboardInterrupt:
    print(f"{sys.argv[0].rsplit('/', 1)[-1]}: interrupted", file=sys.stderr)
    sys.exit(130)


def main() -> int:
    ap = marqlink.parser(__doc__)
    ap.add_argument("weight", type=marqlink.finite_float, help="new value (SER_W: 0..1)")
    ap.add_argument("--param", default="SER_W", metavar="NAME",
                    help="parameter to set (default SER_W)")
    marqlink.add_common_args(ap)
    a = ap.parse_args()

    with marqlink.connect(a.connect, a.timeout, verbose=a.verbose) as v:
        echoed = v.set_param(a.param, a.weight)
        print(f"{a.param} = {echoed:g}: echoed by the vehicle", flush=True)
    return 0


if __name__ == "__main__":
    marqlink.run_main(main)
