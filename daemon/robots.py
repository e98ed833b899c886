"""Which robot the daemon is about to drive (Zenoh): announced robots and the profile check.

Robots announce ``gt/<name>/alive/<profile>/<holder>`` (protocol/transports/zenoh_transport.py).
Before its first command the daemon looks for its robot name: a robot running another
profile, or two robots under one name, is a configuration error (exit 2, nothing sent);
no robot yet is fine (it may start later; the daemon's commands then find it).
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)


def robot_problem(transport, profile: str, timeout: float = 1.0) -> str | None:
    """One line saying why the daemon must not drive this robot, or None."""
    name = transport.robot_name
    mine = [a for a in transport.live_robots(timeout) if a.name == name]
    if not mine:
        log.warning("no robot named %r is announced (yet); commands go out when it joins", name)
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
    log.info("robot %r (%s) is live, lease holder %s", name, robot.profile, robot.holder)
    return None
