"""Process environment for every rclpy process we start: loopback-only DDS, a private domain, logs in the run folder."""
from __future__ import annotations

import os
import random
import socket
import xml.etree.ElementTree as ET
from pathlib import Path

from . import paths

# Set by us (or removed) in every child: anything inherited could widen the DDS transports.
REMOVED_VARS = (
    "ROS_LOCALHOST_ONLY",          # deprecated in Jazzy; maps to LOCALHOST discovery range
    "ROS_STATIC_PEERS",
    "FASTDDS_BUILTIN_TRANSPORTS",  # would override the profile's transports
    "FASTDDS_ENVIRONMENT_FILE",
    "RMW_FASTRTPS_USE_QOS_FROM_XML",
    "CYCLONEDDS_URI",
    "PYTHONPATH",
)
PROFILE_ENV = "RSB_DDS_PROFILE"   # documented switch: another Fast DDS profile (multi-host deployment)
# Domain ids safe on Linux without colliding with the ephemeral port range (REP / ROS docs: 0..101).
DOMAIN_RANGE = range(1, 102)


class EnvError(RuntimeError):
    pass


def dds_profile() -> Path:
    """The Fast DDS profile to use; refuse to go on without one (Fast DDS would fall back to all interfaces)."""
    profile = Path(os.environ.get(PROFILE_ENV) or paths.DDS_PROFILE).resolve()
    if not profile.is_file():
        raise EnvError(f"DDS profile {profile} is missing: refusing to start ROS processes "
                       "(Fast DDS would silently use every network interface)")
    try:
        root = ET.parse(profile).getroot()
    except (ET.ParseError, OSError) as exc:
        raise EnvError(f"DDS profile {profile} is not readable XML: {exc}") from exc
    ns = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
    if not any(p.get("is_default_profile") == "true" for p in root.iter(ns + "participant")):
        raise EnvError(f"DDS profile {profile} has no default participant profile (is_default_profile=\"true\")")
    return profile


class DomainLease:
    """A ROS_DOMAIN_ID held for the life of a run so concurrent runs never share a domain.

    The lock is an abstract-namespace Unix socket named after the domain: machine-wide (per
    network namespace), no file is written, and the kernel frees it when the holder exits.
    """

    def __init__(self, domain_id: int | None = None, rng: random.Random | None = None):
        candidates = [domain_id] if domain_id is not None else list(DOMAIN_RANGE)
        if domain_id is None:
            (rng or random.SystemRandom()).shuffle(candidates)
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        for d in candidates:
            try:
                self._sock.bind(f"\0rsb-ros-domain-{d}")
            except OSError:
                continue
            self.domain_id = d
            return
        self._sock.close()
        raise EnvError(f"no free ROS_DOMAIN_ID among {candidates[:5]}{'...' if len(candidates) > 5 else ''}: "
                       "every one is held by another rsb run on this machine")

    def release(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def ros_env(run_dir: Path, domain_id: int, base: dict | None = None) -> dict:
    """Environment for an rclpy child process of a run."""
    env = dict(os.environ if base is None else base)
    for k in REMOVED_VARS:
        env.pop(k, None)
    profile = str(dds_profile())
    venv = str(paths.VENV)
    log_dir = Path(run_dir) / "log"
    log_dir.mkdir(parents=True, exist_ok=True)
    env.update(
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        FASTRTPS_DEFAULT_PROFILES_FILE=profile,
        FASTDDS_DEFAULT_PROFILES_FILE=profile,
        # SYSTEM_DEFAULT: the rmw leaves the transports to the profile (LOCALHOST would add an
        # unfiltered UDPv4 transport on top of it in Jazzy).
        ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",
        ROS_DOMAIN_ID=str(domain_id),
        ROS_LOG_DIR=str(log_dir),
        ROS_HOME=str(Path(run_dir) / "ros_home"),
        AMENT_PREFIX_PATH=venv,
        PATH=f"{venv}/bin{os.pathsep}{env.get('PATH', '')}",
        PYTHONUNBUFFERED="1",
        RCUTILS_COLORIZED_OUTPUT="0",
        RCUTILS_CONSOLE_OUTPUT_FORMAT="[{severity}] [{time}] [{name}]: {message}",
    )
    from rsb_common.ros_adapter import NATIVE_STACKS_ENV
    env[NATIVE_STACKS_ENV] = "1"          # a node whose DDS teardown hangs writes gdb's C stacks to its log
    return env


def enter(run_dir: Path, domain_id: int) -> dict:
    """Give this process the run's ROS environment (for in-process rclpy); returns it for children."""
    env = ros_env(run_dir, domain_id)
    for k in REMOVED_VARS:
        os.environ.pop(k, None)
    os.environ.update(env)
    return env
