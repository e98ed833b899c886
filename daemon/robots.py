"""Which robot the daemon is about to drive (Zenoh): announced robots and the profile check.

Robots announce ``gt/<name>/alive/<profile>/<holder>`` (protocol/transports/zenoh_transport.py).
Before its first command the daemon looks for its robot name: a robot running another
profile, or two robots under one name, is a configuration error (exit 2, nothing sent);
no robot yet is fine (it may start later; the daemon's commands then find it). A robot
whose lease another live session holds is not an error: the daemon starts, says "another
operator has control" and sends holds only (the robot refuses them as `not_holder`) until
that lease ends; then it takes the lease with a hold, and the robot moves only after this
operator's fresh engagement (docs/ZENOH.md, "Authority over Zenoh").
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)


def robot_problem(transport, profile: str, timeout: float = 1.0) -> str | None:
    """One line saying why the daemon must not drive this robot, or None."""
    name = transport.robot_name
    mine = [a for a in transport.live_robots(timeout) if a.name == name]
    if not mine:
        log.warning(
            "no robot named %r is announced (yet); commands go out when it joins (this "
            "daemon's session is %x)",
            name,
            transport.session,
        )
        return None
    if len(mine) > 1:
        profiles = ", ".join(a.profile for a in mine)
        return (
            f"{len(mine)} robots announce the name {name!r} ({profiles}): each robot needs "
            "its own --robot-name"
        )
    robot = mine[0]
    if robot.profile != profile:
        return (
            f"robot {name!r} runs profile {robot.profile}, this daemon {profile}: refusing to "
            f"drive it (use --profile {robot.profile} or the name of a {profile} robot)"
        )
    holder = robot.holder_session
    if holder:  # another live session has the lease: start anyway, as a standby (holds only)
        log.warning(
            "robot %r: another operator has control (lease holder %s); this daemon's session "
            "is %x: it sends holds only, and gets control only once that lease ends (the "
            "holder silent for the robot's watchdog period, or stopped) and after its zero",
            name,
            robot.holder,
            transport.session,
        )
    else:
        log.info(
            "robot %r (%s) is live, lease free; this daemon's session is %x",
            name,
            robot.profile,
            transport.session,
        )
    return None
