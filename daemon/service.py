"""Assemble and run the daemon: config -> policy -> source -> models -> transport -> loop.

Order matters for safety: everything that can be wrong in the configuration (values,
profile, gain overrides, a missing input file) is checked **before** the transport is
opened, so a bad config exits 2 without sending anything.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
from collections.abc import Callable, Mapping
from typing import Any

from gesture_teleop.daemon.config import ConfigError, DaemonConfig, Layer, load_config
from gesture_teleop.daemon.feeds import (
    FastFeed,
    Feed,
    LiveFeed,
    LoopingSource,
    PacedFeed,
    wall_us,
)
from gesture_teleop.daemon.logsetup import set_level, setup_logging
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.policy.base import TeleopPolicy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.signals import SignalFlags
from gesture_teleop.daemon.systemd import Notifier
from gesture_teleop.protocol.messages import ProfileId

log = logging.getLogger("gesture_teleop.daemon")

#: Test-only hook (documented in docs/SERVICE.md): stall the main loop after this many
#: seconds, so a test can check that the systemd watchdog pings stop.
STALL_ENV = "GESTURE_TELEOP_TEST_STALL_AFTER_S"


def profile_id(policy: TeleopPolicy) -> ProfileId:
    return ProfileId(getattr(policy, "profile_id", ProfileId.NONE))


def build_policy_checked(config: DaemonConfig) -> TeleopPolicy:
    """The profile's policy with its overrides, or a ConfigError naming the key."""
    from gesture_teleop.daemon.policy import build_policy

    profile, overrides = config.policy.profile, dict(config.policy.overrides)
    try:
        return build_policy(profile, overrides or None)
    except (ValueError, KeyError, TypeError) as exc:
        key = getattr(exc, "key", "")
        message = getattr(exc, "message", None) or str(exc).strip("'\"")
        if key:
            full = f"policy.overrides.{key}" if overrides else f"policy.{key}"
        else:
            full = "policy.profile" if not overrides else "policy"
        raise ConfigError(full, message, f"profile {profile!r}") from None


def check_gestures(config: DaemonConfig) -> None:
    """The gesture weights load (an enrolled ``perception.operator`` exists and is
    readable), or a ConfigError before anything is opened or logged."""
    from gesture_teleop.daemon.pipeline import load_gestures

    load_gestures(config)


def is_camera_spec(spec: str) -> bool:
    from gesture_teleop.daemon.sources import is_camera_spec as source_is_camera

    return source_is_camera(spec)


def source_opener(config: DaemonConfig) -> Callable[[], Any]:
    from gesture_teleop.daemon.sources import open_source

    src = config.source
    options = {"width": src.width, "height": src.height, "fps": src.fps}

    def open_it():
        return (
            open_source(src.spec, **options) if is_camera_spec(src.spec) else open_source(src.spec)
        )

    return open_it


def build_feed(config: DaemonConfig) -> Feed:
    """The frame feed. Finite sources are opened now (a missing file is a config error);
    a camera is opened by its grabber thread, which retries for as long as it takes."""
    from gesture_teleop.daemon import sources

    opener = source_opener(config)
    if is_camera_spec(config.source.spec):
        return LiveFeed(opener, reconnect_max_s=config.source.reconnect_max_s).start()
    try:
        source = LoopingSource(opener) if config.source.loop else opener()
    except (OSError, ValueError, sources.SourceConfigError) as exc:
        raise ConfigError("source.spec", str(exc)) from None
    except sources.SourceError as exc:
        raise ConfigError("source.spec", str(exc)) from None
    retryable = (sources.CorruptFrame,)
    if config.loop.as_fast_as_possible:
        return FastFeed(source, retryable)
    return PacedFeed(source, retryable, speed=config.source.replay_speed)


def check_config(config_path: str | None, flags: Layer) -> int:
    """`--check-config`: everything `run` validates before it opens the transport."""
    try:
        config = load_config(config_path, flags)
        build_policy_checked(config)
        check_gestures(config)
    except ConfigError as exc:
        print(f"gesture-daemon: {exc}", file=sys.stderr)
        return 2
    print(f"config ok: {config.path or '(defaults, no file)'}, profile {config.policy.profile}")
    return 0


def run_service(
    config_path: str | None,
    flags: Layer,
    environ: Mapping[str, str] | None = None,
) -> int:
    environ = os.environ if environ is None else environ
    try:
        config = load_config(config_path, flags, environ)
    except ConfigError as exc:
        print(f"gesture-daemon: {exc}", file=sys.stderr)
        return 2
    setup_logging(config.service.log_level, environ)
    signal_flags = SignalFlags().install()  # early: a SIGTERM during start-up still stops cleanly
    try:
        return _run(config, config_path, flags, environ, signal_flags)
    except ConfigError as exc:
        print(f"gesture-daemon: {exc}", file=sys.stderr)
        return 2
    finally:
        signal_flags.restore()


def _run(
    config: DaemonConfig,
    config_path: str | None,
    flags: Layer,
    environ: Mapping[str, str],
    signal_flags: SignalFlags,
) -> int:
    from gesture_teleop.daemon.perception.models import ModelError
    from gesture_teleop.daemon.pipeline import build_perception
    from gesture_teleop.protocol.transports import open_transport

    policy = build_policy_checked(config)
    check_gestures(config)
    feed = build_feed(config)
    notifier = Notifier(environ)
    log.info("config: %s", config.path or "(defaults, no file)")
    closers: list[Callable[[], None]] = [feed.close]
    try:
        try:
            perceive = build_perception(
                config,
                needs_pose=policy.needs_pose,
                needs_trackers=getattr(feed, "kind", "frames") == "frames",
            )
        except ModelError as exc:
            print(f"gesture-daemon: {exc}", file=sys.stderr)
            return 1
        closers.append(perceive.close)
        frame_timeout = config.loop.frame_timeout_s
        fps = (getattr(feed, "fps", None) or config.source.fps) * config.source.replay_speed
        settings = dataclasses.replace(config.loop, frame_timeout_s=max(frame_timeout, 2.5 / fps))

        if signal_flags.stop_requested:  # signalled while the models loaded: nothing was sent
            log.info("stopped during start-up")
            return 0
        # Nothing has been sent until here.
        transport = open_transport(config.transport.name, **config.transport_options())
        closers.append(transport.close)
        preview = None
        if config.preview.port:
            from gesture_teleop.daemon.preview.overlay import menu_buttons
            from gesture_teleop.daemon.preview.server import PreviewServer

            preview = PreviewServer(
                config.preview, profile_name=config.policy.profile, buttons=menu_buttons(policy)
            ).start()
            closers.append(preview.close)
            log.info("preview on http://%s:%d/", config.preview.bind, preview.port)

        stall = environ.get(STALL_ENV)
        loop = TeleopLoop(
            feed,
            perceive,
            policy,
            Publisher(transport),
            settings,
            profile=profile_id(policy),
            profile_name=config.policy.profile,
            status_interval_s=config.service.status_interval_s,
            notifier=notifier,
            flags=signal_flags,
            preview=preview,
            on_reload=Reloader(config, config_path, flags, environ, notifier),
            stall_after_s=float(stall) if stall else None,
            ready_timeout_s=config.service.ready_timeout_s,
            # live and paced sources keep the command rate while a slow frame is tracked;
            # an as-fast-as-possible replay stays strictly one command set per frame
            threaded_perception=not settings.as_fast_as_possible,
        )
        log.info(
            "running: source=%s profile=%s transport=%s rate=%.0f Hz",
            config.source.spec,
            config.policy.profile,
            config.transport.name,
            settings.command_rate_hz,
        )
        return loop.run()
    finally:
        for close in reversed(closers):
            try:
                close()
            except Exception:
                log.debug("close failed", exc_info=True)


class Reloader:
    """SIGHUP: re-read file + environment (+ the original flags). A valid new config
    replaces the loop settings and, if the profile or its gains changed, the policy (after
    a stop from the old one). A bad one is refused and the old config kept, with the reason
    logged. Transport, source, perception and preview changes need a restart."""

    RESTART_SECTIONS = ("transport", "source", "perception", "preview")

    def __init__(
        self,
        config: DaemonConfig,
        config_path: str | None,
        flags: Layer,
        environ: Mapping[str, str],
        notifier: Notifier,
    ) -> None:
        self.config = config
        self._path = config_path
        self._flags = flags
        self._environ = environ
        self._notifier = notifier

    def __call__(self, loop: TeleopLoop) -> None:
        self._notifier.reloading()
        try:
            new = load_config(self._path, self._flags, self._environ)
            policy = None
            if new.policy != self.config.policy:
                policy = build_policy_checked(new)
        except ConfigError as exc:
            log.error("SIGHUP: keeping the old config: %s", exc)
            self._notifier.reloaded()
            return
        pending = [s for s in self.RESTART_SECTIONS if getattr(new, s) != getattr(self.config, s)]
        if pending:
            log.warning("SIGHUP: changes to [%s] take effect on restart", ", ".join(pending))
        if policy is not None:
            loop.publisher.publish_commands(
                loop.policy.stop(loop.policy_time(loop.clock())), wall_us()
            )
            loop.policy = policy
            loop.profile = profile_id(policy)
            loop.profile_name = new.policy.profile
        timeout = max(new.loop.frame_timeout_s, loop.settings.frame_timeout_s)
        loop.settings = dataclasses.replace(new.loop, frame_timeout_s=timeout)
        loop.status_interval_s = new.service.status_interval_s
        set_level(new.service.log_level)
        kept = {s: getattr(self.config, s) for s in self.RESTART_SECTIONS}
        self.config = dataclasses.replace(new, **kept)
        log.info("SIGHUP: config reloaded (%s)", new.path or "no file")
        self._notifier.reloaded()
