"""Assemble and run the daemon: config -> policy -> source -> models -> preview ->
transport -> loop.

Order matters for safety: everything that can be wrong in the configuration (values and
their bounds, profile, gain overrides, a missing input file, a corrupt model file, a
preview address or port that cannot be bound) is checked **before** the transport is
opened, so a bad config exits 2 without sending anything. Once the transport is open,
every way out sends a stop first (the loop's guard, TeleopLoop.run). Exit statuses:
common/errors.py and docs/SERVICE.md.
"""

from __future__ import annotations

import dataclasses
import errno
import logging
import os
import socket
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gesture_teleop.common.errors import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, report
from gesture_teleop.common.notify import Notifier
from gesture_teleop.daemon import native_log
from gesture_teleop.daemon.allocator import steady_heap
from gesture_teleop.daemon.config import (
    MAX_FRAME_TIMEOUT_S,
    ConfigError,
    DaemonConfig,
    Layer,
    load_config,
)
from gesture_teleop.daemon.feeds import (
    FastFeed,
    Feed,
    GrabbedPacedFeed,
    LiveFeed,
    PacedFeed,
    wall_us,
)
from gesture_teleop.daemon.logsetup import set_level, setup_logging
from gesture_teleop.daemon.loop import TeleopLoop
from gesture_teleop.daemon.policy.base import TeleopPolicy
from gesture_teleop.daemon.publisher import Publisher
from gesture_teleop.daemon.robotlink import RobotLink
from gesture_teleop.daemon.signals import FatalSignal, SignalFlags
from gesture_teleop.protocol.authority import (
    NO_KEY_WARNING,
    KeyFileError,
    load_key,
    resolve_key_file,
)
from gesture_teleop.protocol.messages import BaseVelocity

if TYPE_CHECKING:  # the sources package (OpenCV) is imported when the source is opened
    from gesture_teleop.daemon.sources import FrameSource

log = logging.getLogger("gesture_teleop.daemon")


def build_policy_checked(config: DaemonConfig) -> TeleopPolicy:
    """The profile's policy with its overrides, or a ConfigError naming the key (a profile
    key is named under ``policy.overrides`` when overrides were given, as they may set it)."""
    from gesture_teleop.daemon.policy import build_policy

    profile, overrides = config.policy.profile, dict(config.policy.overrides)
    if config.policy.preset:
        overrides["preset"] = config.policy.preset
    source = f"profile {profile!r}"
    try:
        return build_policy(profile, overrides or None)
    except ConfigError as exc:
        if exc.key == "preset" and config.policy.preset:
            key = "policy.preset"
        elif exc.key in ("profile", ""):
            key = "policy.profile"
        else:
            key = f"policy.overrides.{exc.key}" if overrides else f"policy.{exc.key}"
        raise ConfigError(key, exc.message, source) from None
    except (ValueError, KeyError, TypeError) as exc:  # a profile that builds no policy
        message = str(exc).strip("'\"")
        raise ConfigError("policy" if overrides else "policy.profile", message, source) from None


def check_gestures(config: DaemonConfig) -> None:
    """The gesture weights load (an enrolled ``perception.operator`` exists and is
    readable), or a ConfigError before anything is opened or logged."""
    from gesture_teleop.daemon.pipeline import load_gestures

    load_gestures(config)


def is_camera_spec(spec: str) -> bool:
    from gesture_teleop.daemon.sources import is_camera_spec as source_is_camera

    return source_is_camera(spec)


def source_opener(config: DaemonConfig) -> Callable[[], FrameSource]:
    from gesture_teleop.daemon.sources import open_source

    src = config.source
    options = {"width": src.width, "height": src.height, "fps": src.fps}

    def open_it() -> FrameSource:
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
        source = sources.LoopingSource(opener) if config.source.loop else opener()
    except (OSError, ValueError, sources.SourceError) as exc:
        raise ConfigError("source.spec", str(exc)) from None
    retryable = (sources.CorruptFrame,)
    if config.loop.as_fast_as_possible:
        return FastFeed(source, retryable)
    speed = config.source.replay_speed
    if source.kind == "frames":  # images to decode: as a camera does
        return GrabbedPacedFeed(source, retryable, speed=speed)
    return PacedFeed(source, retryable, speed=speed)  # a trace: nothing to decode


class StartupError(RuntimeError):
    """The environment is not ready (a transport that cannot open, a model cache that
    cannot load): one line, exit 1, so systemd retries."""


def check_model_files(config: DaemonConfig) -> None:
    """Model files given by path must be .task bundles of the right kind (a zip listing,
    cheap): a ConfigError naming the key otherwise. The cache is checked when it loads."""
    from gesture_teleop.daemon.perception.models import (
        HAND_BUNDLE_MEMBERS,
        POSE_BUNDLE_MEMBERS,
        ModelError,
        check_task_file,
    )

    p = config.perception
    for key, path, members in (
        ("perception.hand_model", p.hand_model, HAND_BUNDLE_MEMBERS),
        ("perception.pose_model", p.pose_model, POSE_BUNDLE_MEMBERS),
    ):
        if not path:
            continue
        try:
            check_task_file(Path(path), members)
            bad = [m for m in members if not _is_tflite(Path(path), m)]
        except (ModelError, OSError, zipfile.BadZipFile) as exc:
            raise ConfigError(key, str(exc)) from None
        if bad:
            raise ConfigError(key, f"{path}: {', '.join(bad)} is not a TFLite model (corrupt?)")


def _is_tflite(bundle: Path, member: str) -> bool:
    """A TFLite flatbuffer carries the file identifier ``TFL3`` at bytes 4..8."""
    with zipfile.ZipFile(bundle) as archive, archive.open(member) as model:
        return model.read(8)[4:8] == b"TFL3"


def load_transport_key(config: DaemonConfig, environ: Mapping[str, str]) -> bytes | None:
    """The configured key (or the systemd credential), or None; a ConfigError naming
    transport.key_file when the file cannot be used."""
    path = resolve_key_file(config.transport.key_file or None, environ)
    if path is None:
        return None
    try:
        return load_key(path)
    except KeyFileError as exc:
        raise ConfigError("transport.key_file", str(exc)) from None


def check_config(config_path: str | None, flags: Layer) -> int:
    """`--check-config`: everything `run` validates before it opens the transport."""
    try:
        config = load_config(config_path, flags)
        build_policy_checked(config)
        check_model_files(config)
        check_gestures(config)
        load_transport_key(config, os.environ)
    except ConfigError as exc:
        return report(exc)
    print(f"config ok: {config.path or '(defaults, no file)'}, profile {config.policy.profile}")
    return EXIT_OK


def run_service(
    config_path: str | None,
    flags: Layer,
    environ: Mapping[str, str] | None = None,
) -> int:
    """Exit statuses: 0 after an orderly stop, 2 for a configuration or usage error (one
    line, nothing sent), 1 for anything else (one line; a stop was sent if the transport
    was open). A fatal signal ends the process with that signal, after the stop."""
    environ = os.environ if environ is None else environ
    try:
        config = load_config(config_path, flags, environ)
    except ConfigError as exc:
        return report(exc)
    setup_logging(config.service.log_level, environ)
    # before any model or camera: native libraries' output to our log (daemon/native_log.py)
    native_log.configure(verbose=config.service.log_level == "debug")
    steady_heap()  # before the first frame (daemon/allocator.py)
    signal_flags = SignalFlags().install()  # early: a SIGTERM during start-up still stops cleanly
    fatal: FatalSignal | None = None
    try:
        return _run(config, config_path, flags, environ, signal_flags)
    except ConfigError as exc:
        return report(exc)
    except StartupError as exc:
        return report(exc, status=EXIT_FAILURE)
    except FatalSignal as exc:
        fatal = exc
        return EXIT_FAILURE
    except Exception as exc:  # before the transport opened: nothing was sent
        log.debug("start-up failed", exc_info=True)
        return report(f"start-up failed: {type(exc).__name__}: {exc}", status=EXIT_FAILURE)
    finally:
        signal_flags.restore()
        if fatal is not None:
            fatal.reraise()


def effective_frame_timeout(configured: float, fps: float) -> float:
    """At least 2.5 frame intervals of the source (a 10 fps camera must not flap into stop
    between frames), at most MAX_FRAME_TIMEOUT_S whatever the source."""
    return min(max(configured, 2.5 / fps), MAX_FRAME_TIMEOUT_S)


def build_perception_checked(
    config: DaemonConfig, policy: TeleopPolicy, feed: Feed, frame_budget_s: float
) -> Any:
    """The perception stage; a model that will not load is a ConfigError naming the key
    when the user gave its path, a StartupError (the cache) otherwise."""
    from gesture_teleop.daemon.perception.models import ModelError
    from gesture_teleop.daemon.pipeline import build_perception

    check_model_files(config)
    p = config.perception
    try:
        return build_perception(
            config,
            needs_pose=policy.needs_pose,
            needs_trackers=feed.kind == "frames",
            frame_budget_s=frame_budget_s,
        )
    except ModelError as exc:
        raise StartupError(str(exc)) from None
    except (ValueError, RuntimeError, OSError) as exc:  # MediaPipe: not a valid model
        message = " ".join(str(exc).split()) or type(exc).__name__
        if p.hand_model or p.pose_model:
            keys = [k for k, v in (("hand_model", p.hand_model), ("pose_model", p.pose_model)) if v]
            key = "perception." + "/".join(keys)
            raise ConfigError(key, f"cannot load the model: {message}") from None
        raise StartupError(
            f"cannot load the cached models ({message}); run `gesture-daemon models fetch`"
        ) from None


def open_preview(config: DaemonConfig, policy: TeleopPolicy) -> Any:
    """The preview server, bound before the transport opens: a bad address or a port in
    use is a ConfigError (exit 2, nothing sent)."""
    from gesture_teleop.daemon.pipeline import operator_frame
    from gesture_teleop.daemon.preview.server import PreviewServer

    try:
        return PreviewServer(
            config.preview,
            profile_name=config.policy.profile,
            buttons=policy.menu_buttons,
            flip_image=operator_frame(config).flip_x,
        )
    except OSError as exc:
        in_use = exc.errno in (errno.EADDRINUSE, errno.EACCES)
        key = "preview.port" if in_use and not isinstance(exc, socket.gaierror) else "preview.bind"
        address = f"{config.preview.bind}:{config.preview.port}"
        reason = exc.strerror or str(exc)
        raise ConfigError(key, f"cannot serve the preview on {address}: {reason}") from None


def open_transport_checked(config: DaemonConfig, key: bytes | None) -> Any:
    """The transport, or a StartupError naming the settings (exit 1: a CAN link that is
    not up yet or a missing multicast route may be there on systemd's next try)."""
    from gesture_teleop.protocol.transports import open_transport

    t = config.transport
    try:
        return open_transport(t.name, key=key, **config.transport_options())
    except Exception as exc:
        keys = {"can": "can_interface/can_channel", "lcm": "lcm_url"}.get(t.name, "name")
        message = " ".join(str(exc).split())
        raise StartupError(f"transport.{keys}: {message}") from None


def _run(
    config: DaemonConfig,
    config_path: str | None,
    flags: Layer,
    environ: Mapping[str, str],
    signal_flags: SignalFlags,
) -> int:
    from gesture_teleop.daemon.pipeline import operator_frame

    policy = build_policy_checked(config)
    key = load_transport_key(config, environ)
    check_gestures(config)
    feed = build_feed(config)
    notifier = Notifier(environ)
    closers: list[Callable[[], None]] = [feed.close]
    try:
        fps = (feed.fps or config.source.fps) * config.source.replay_speed
        perceive = build_perception_checked(config, policy, feed, frame_budget_s=1.0 / fps)
        closers.append(perceive.close)
        frame_timeout = effective_frame_timeout(config.loop.frame_timeout_s, fps)
        settings = dataclasses.replace(config.loop, frame_timeout_s=frame_timeout)
        preview = None
        if config.preview.port:
            preview = open_preview(config, policy)
            closers.append(preview.close)

        if signal_flags.stop_requested:  # signalled while the models loaded: nothing was sent
            log.info("stopped during start-up")
            return EXIT_OK
        recorder = open_mcap_sink(config)
        if recorder is not None:
            closers.append(recorder.close)
        # Nothing has been sent until here. From here on every way out sends a stop: the
        # loop's guard (TeleopLoop.run), or emergency_stop if the loop never started.
        transport = open_transport_checked(config, key)
        closers.append(transport.close)
        if key is None:
            log.warning("%s", NO_KEY_WARNING)
        if config.transport.name == "zenoh":
            from gesture_teleop.daemon.robots import robot_problem

            problem = robot_problem(transport, config.policy.profile)
            if problem:  # still nothing sent: not our robot, so no stop either
                return report(problem, status=EXIT_USAGE)
        log.info("config: %s", config.path or "(defaults, no file)")
        log.info("operator frame: %s", operator_frame(config).describe())
        # RobotState in: the nonce to echo, the lease, the robot's state (daemon/robotlink.py)
        link = RobotLink(transport)
        publisher = Publisher(transport, link)
        try:
            if preview is not None:
                if transport.carries_view:
                    from gesture_teleop.daemon.preview.robotview import RobotView

                    preview.robot_view = RobotView(getattr(transport, "robot_name", ""))
                    transport.subscribe_view(preview.robot_view.on_frame)
                preview.start()
                log.info("preview on http://%s:%d/", config.preview.bind, preview.port)
            loop = TeleopLoop(
                feed,
                perceive,
                policy,
                publisher,
                settings,
                profile=policy.profile_id,
                profile_name=config.policy.profile,
                status_interval_s=config.service.status_interval_s,
                notifier=notifier,
                flags=signal_flags,
                preview=preview,
                recorder=recorder,
                link=link,
                on_reload=Reloader(config, config_path, flags, environ, notifier, fps),
                ready_timeout_s=config.service.ready_timeout_s,
                # live and paced sources keep the command rate while a slow frame is
                # tracked; an as-fast-as-possible replay stays strictly one set per frame
                threaded_perception=not settings.as_fast_as_possible,
            )
        except BaseException:
            emergency_stop(publisher, policy, config.loop.stop_repeats, notifier)
            raise
        if preview is not None:
            preview.live_robot = lambda: (link.view(), loop.policy.hold_reason)
        log.info(
            "running: source=%s profile=%s transport=%s rate=%.0f Hz model=%s",
            config.source.spec,
            config.policy.profile,
            config.transport.name,
            settings.command_rate_hz,
            getattr(perceive, "model_variant", "none"),
        )
        return loop.run()
    finally:
        for close in reversed(closers):
            try:
                close()
            except Exception:
                log.debug("close failed", exc_info=True)


def emergency_stop(
    publisher: Publisher, policy: TeleopPolicy, repeats: int, notifier: Notifier
) -> None:
    """A stop on an open transport before the loop took over (its guard does the same)."""
    log.error("start-up failed after the transport opened: sending a stop")
    notifier.stopping("stopping (start-up failed)")
    try:
        stop = policy.stop(0.0)
    except Exception:
        stop = None
    for _ in range(repeats):
        if stop is not None:
            publisher.publish_commands(stop, wall_us())
        else:
            publisher.publish(BaseVelocity(0.0, 0.0, valid=True), wall_us())


def open_mcap_sink(config: DaemonConfig):
    """The `--record-mcap` log, opened before anything is sent (a bad path is a config
    error, exit 2)."""
    if not config.record.mcap:
        return None
    import importlib.util

    if importlib.util.find_spec("mcap") is None:
        raise ConfigError("record.mcap", "needs the `record` extra (the mcap package)")
    from gesture_teleop.daemon.mcap_sink import McapSink

    try:
        sink = McapSink(
            Path(config.record.mcap),
            profile_name=config.policy.profile,
            image_fps=config.record.mcap_image_fps,
            jpeg_quality=config.record.mcap_jpeg_quality,
        )
    except OSError as exc:
        raise ConfigError("record.mcap", f"cannot write {config.record.mcap}: {exc}") from None
    log.info("MCAP session log: %s", config.record.mcap)
    return sink.start()


class Reloader:
    """SIGHUP: re-read file + environment (+ the original flags). A valid new config
    replaces the loop settings and, if the profile or its gains changed, the policy (after
    a stop from the old one). A bad one is refused and the old config kept, with the reason
    logged. Transport, source, perception and preview changes need a restart. Nothing a
    reload reads (a file that is not UTF-8 or not TOML, bad values, a profile that fails)
    can stop the daemon: every error is one logged line and the old config stays."""

    RESTART_SECTIONS = ("transport", "source", "camera", "perception", "preview", "record")

    def __init__(
        self,
        config: DaemonConfig,
        config_path: str | None,
        flags: Layer,
        environ: Mapping[str, str],
        notifier: Notifier,
        source_fps: float = 30.0,
    ) -> None:
        self.config = config
        self._source_fps = source_fps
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
        except Exception as exc:  # anything else a file can provoke
            log.error("SIGHUP: keeping the old config: %s: %s", type(exc).__name__, exc)
            log.debug("SIGHUP failed", exc_info=True)
            self._notifier.reloaded()
            return
        pending = [s for s in self.RESTART_SECTIONS if getattr(new, s) != getattr(self.config, s)]
        if pending:
            log.warning("SIGHUP: changes to [%s] take effect on restart", ", ".join(pending))
        if policy is not None:
            loop.swap_policy(policy, new.policy.profile)
        timeout = effective_frame_timeout(new.loop.frame_timeout_s, self._source_fps)
        settings = dataclasses.replace(new.loop, frame_timeout_s=timeout)
        loop.apply_settings(settings, new.service.status_interval_s)
        set_level(new.service.log_level)
        kept = {s: getattr(self.config, s) for s in self.RESTART_SECTIONS}
        self.config = dataclasses.replace(new, **kept)
        log.info("SIGHUP: config reloaded (%s)", new.path or "no file")
        self._notifier.reloaded()
