"""The gearwatch frame service for Python programs (iceoryx2's own bindings, 0.10).

One machine's frames live on the iceoryx2 publish-subscribe service
``gearwatch/<machine>/accel`` (service type ipc): payload a slice of f32
(channel-major, ``channels x samples`` accelerations in m/s^2), user header
:class:`FrameHeader`. The QoS below is the one every side must open the service with;
the event service ``gearwatch/<machine>/accel-event`` wakes subscribers after each
frame. docs/interfaces.md describes every field.

Both examples share this module: ``read_frames.py`` (a subscriber) and
``publish_frames.py`` (a publisher the detector daemon judges).
"""

import ctypes
import os

import iceoryx2 as iox2

#: Version of the header layout (``FrameHeader.version``).
FORMAT_VERSION = 2
#: ``FrameHeader.flags`` bit: the angles come from the two key-phasor channels.
FLAG_ANGLES_FROM_KEY_PHASORS = 1
#: ``FrameHeader.flags`` bit, with the one above: the driven shaft's key phasor alone.
FLAG_ONE_KEY_PHASOR = 2
#: Frames a subscriber may hold before it loses the oldest (safe overflow).
SUBSCRIBER_BUFFER = 16
#: Most subscribers per machine.
MAX_SUBSCRIBERS = 16


class FrameHeader(ctypes.Structure):
    """The frame's user header, ``#[repr(C)]`` on the Rust side (136 bytes, align 8)."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("channels", ctypes.c_uint32),
        ("samples", ctypes.c_uint32),
        ("measurement_channel", ctypes.c_uint32),
        ("sequence", ctypes.c_uint64),
        ("first_sample", ctypes.c_uint64),
        ("sample_rate_hz", ctypes.c_double),
        ("send_time_ns", ctypes.c_uint64),
        ("speed_rpm", ctypes.c_double),
        ("load_nm", ctypes.c_double),
        ("angle_driving_rad", ctypes.c_double),
        ("angle_driven_rad", ctypes.c_double),
        ("crack_state_id", ctypes.c_uint64),
        ("crack_since_sample", ctypes.c_uint64),
        ("flags", ctypes.c_uint32),
        ("tach_channel_driving", ctypes.c_uint32),
        ("tach_channel_driven", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("tach_threshold", ctypes.c_double),
        ("tach_angle_driving_rad", ctypes.c_double),
        ("tach_angle_driven_rad", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        """The type name the Rust side registers (``#[type_name]``); must match."""
        return "gearwatch::FrameHeader/2"


def node(name: str) -> "iox2.Node":
    """A node under gearwatch's prefix: ``GEARWATCH_IOX_PREFIX`` if set (as the daemons
    read it), else iceoryx2's default."""
    cfg = iox2.config.default()
    prefix = os.environ.get("GEARWATCH_IOX_PREFIX")
    if prefix:
        cfg.global_cfg.prefix = iox2.FileName.new(prefix)
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .config(cfg)
        .create(iox2.ServiceType.Ipc)
    )


def frame_service(n: "iox2.Node", machine: str):
    """The machine's frame service, opened or created with gearwatch's QoS."""
    return (
        n.service_builder(iox2.ServiceName.new(f"gearwatch/{machine}/accel"))
        .publish_subscribe(iox2.Slice[ctypes.c_float])
        .user_header(FrameHeader)
        .max_publishers(1)
        .max_subscribers(MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .history_size(0)
        .enable_safe_overflow(True)
        .open_or_create()
    )


def event_service(n: "iox2.Node", machine: str):
    """The machine's frame event service (a notification after each frame)."""
    return (
        n.service_builder(iox2.ServiceName.new(f"gearwatch/{machine}/accel-event"))
        .event()
        .open_or_create()
    )
