"""`gesture-daemon protocol`: where the installed wire contract is, and Java types for lcm-spy.

gesture-daemon protocol path            the DBC and the .lcm folder, one labelled line each
gesture-daemon protocol path --dbc      only the DBC:  candump can0 | cantools decode $(...)
gesture-daemon protocol path --lcm      only the folder of the .lcm files
gesture-daemon protocol java-jar OUT    build OUT (lcm-gen --java + javac + jar) for lcm-spy:
                                        CLASSPATH=OUT lcm-spy
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "print the installed DBC/.lcm paths, or build the Java LCM types jar for lcm-spy"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    path = actions.add_parser("path", help="print the installed DBC and .lcm locations")
    only = path.add_mutually_exclusive_group()
    only.add_argument("--dbc", action="store_true", help="only the DBC file (teleop.dbc)")
    only.add_argument("--lcm", action="store_true", help="only the folder of the .lcm files")
    jar = actions.add_parser(
        "java-jar", help="build the Java LCM types into a jar (needs a JDK) for lcm-spy"
    )
    jar.add_argument("out", type=Path, metavar="OUT", help="jar file to write")


def run(args: argparse.Namespace) -> int:
    if args.action == "path":
        from gesture_teleop.protocol.can_codec import DBC_PATH
        from gesture_teleop.protocol.lcmgen import LCM_DIR

        if args.dbc:
            print(DBC_PATH)
        elif args.lcm:
            print(LCM_DIR)
        else:
            print(f"dbc  {DBC_PATH}\nlcm  {LCM_DIR}")
        return 0
    from gesture_teleop.protocol.lcmjava import JavaBuildError, build_jar

    try:
        out = build_jar(args.out)
    except (JavaBuildError, OSError) as exc:
        print(f"gesture-daemon protocol java-jar: {exc}", file=sys.stderr)
        return 1
    print(out)
    return 0
