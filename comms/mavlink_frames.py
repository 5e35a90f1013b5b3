"""Frame conversions between the scenario frame and MAVLink's, for the codec.

Scenario (the rest of the project): earth ENU (x east, y north, z up), yaw
from +x (east) towards +y (north), counter-clockwise seen from above; body FLU
(forward, left, up); attitude as ZYX Euler angles, R_enu_flu = Rz(yaw) Ry(pitch) Rx(roll).

MAVLink: earth local NED (north, east, down), body FRD (forward, right, down),
R_ned_frd = Rz(yaw) Ry(pitch) Rx(roll) with the NED/FRD angles.

The two are related by fixed axis permutations,

    R_ned_frd = T_ned_enu R_enu_flu T_flu_frd,
    T_ned_enu = [[0, 1, 0], [1, 0, 0], [0, 0, -1]] = Rx(pi) Rz(-pi/2),
    T_flu_frd = diag(1, -1, -1) = Rx(pi),

and conjugating Rz(a) and Ry(b) by Rx(pi) negates their angles, so
R_ned_frd = Rz(pi/2 - yaw) Ry(-pitch) Rx(roll): roll is kept, pitch negated,
yaw_ned = pi/2 - yaw_enu. Rates follow: Euler-angle rates (roll, -pitch, -yaw);
body rates about (forward, right, down) are (p, -q, -r). Every map here is its
own inverse. tests/test_mavlink_codec.py checks them against rotation matrices.

Quaternions are (w, x, y, z), as MAVLink's ``q`` fields; the functions that read
one accept any non-zero scale (a float32 quaternion is not exactly unit).
Only the codec (comms/mavlink_codec.py) uses this module: the rest of the
project never sees NED.
"""

from __future__ import annotations

import math

from comms.frames import wrap_angle_rad

HALF_PI = 0.5 * math.pi

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def enu_to_ned(x_east: float, y_north: float, z_up: float) -> Vec3:
    """(north, east, down) of an ENU vector: a permutation and one sign, exact in floating point."""
    return (y_north, x_east, -z_up)


def ned_to_enu(north: float, east: float, down: float) -> Vec3:
    """(x east, y north, z up) of a NED vector (the inverse of :func:`enu_to_ned`)."""
    return (east, north, -down)


def flu_to_frd(forward: float, left: float, up: float) -> Vec3:
    """(forward, right, down) of an FLU vector; also maps FLU body rates to FRD ones."""
    return (forward, -left, -up)


def frd_to_flu(forward: float, right: float, down: float) -> Vec3:
    """(forward, left, up) of an FRD vector (the inverse of :func:`flu_to_frd`)."""
    return (forward, -right, -down)


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading from north towards east of a yaw from east towards north, in [-pi, pi)."""
    return wrap_angle_rad(HALF_PI - yaw_enu_rad)


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """Yaw from east towards north of a heading from north towards east, in [-pi, pi)."""
    return wrap_angle_rad(HALF_PI - yaw_ned_rad)


def euler_enu_to_ned(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """NED/FRD ZYX angles of the ENU/FLU ZYX angles: (roll, -pitch, pi/2 - yaw), roll and yaw wrapped."""
    return (wrap_angle_rad(roll_rad), -pitch_rad, yaw_enu_to_ned(yaw_rad))


def euler_ned_to_enu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Vec3:
    """ENU/FLU ZYX angles of the NED/FRD ZYX angles (the inverse of :func:`euler_enu_to_ned`)."""
    return (wrap_angle_rad(roll_rad), -pitch_rad, yaw_ned_to_enu(yaw_rad))


def euler_rates_enu_to_ned(roll_rate: float, pitch_rate: float, yaw_rate: float) -> Vec3:
    """NED/FRD Euler-angle rates of ENU/FLU ones (its own inverse)."""
    return (roll_rate, -pitch_rate, -yaw_rate)


def quaternion_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Unit quaternion (w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> Vec3:
    """ZYX (roll, pitch, yaw) of a quaternion of any non-zero scale; pitch in [-pi/2, pi/2].

    Every argument below is homogeneous of degree 2 in q, so no normalisation is
    needed; pitch is taken with atan2 against cos(pitch) = |(R00, R10)|, which
    stays accurate near +-pi/2 where asin would not. Raises ZeroDivisionError for q = 0.
    """
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    if ww + xx + yy + zz == 0.0:
        raise ZeroDivisionError("zero quaternion")
    r00 = ww + xx - yy - zz
    r10 = 2.0 * (x * y + w * z)
    return (
        math.atan2(2.0 * (w * x + y * z), ww + zz - xx - yy),
        math.atan2(2.0 * (w * y - x * z), math.hypot(r00, r10)),
        math.atan2(r10, r00),
    )


def rotation_from_quaternion(w: float, x: float, y: float, z: float) -> Mat3:
    """Rotation matrix (rows) of a quaternion of any non-zero scale: orthogonal to rounding."""
    s = 2.0 / (w * w + x * x + y * y + z * z)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return (
        (1.0 - yy - zz, xy - wz, xz + wy),
        (xy + wz, 1.0 - xx - zz, yz - wx),
        (xz - wy, yz + wx, 1.0 - xx - yy),
    )


def rotate(r: Mat3, v: Vec3) -> Vec3:
    """R v."""
    a, b, c = r
    return (a[0] * v[0] + a[1] * v[1] + a[2] * v[2],
            b[0] * v[0] + b[1] * v[1] + b[2] * v[2],
            c[0] * v[0] + c[1] * v[1] + c[2] * v[2])


def rotate_transposed(r: Mat3, v: Vec3) -> Vec3:
    """R^T v."""
    a, b, c = r
    return (a[0] * v[0] + b[0] * v[1] + c[0] * v[2],
            a[1] * v[0] + b[1] * v[1] + c[1] * v[2],
            a[2] * v[0] + b[2] * v[1] + c[2] * v[2])


def body_rates_from_euler_rates(roll_rad: float, pitch_rad: float,
                                roll_rate: float, pitch_rate: float, yaw_rate: float) -> Vec3:
    """Body angular velocity (p, q, r) of ZYX Euler-angle rates (same form in ENU/FLU and NED/FRD)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return (
        roll_rate - sp * yaw_rate,
        cr * pitch_rate + sr * cp * yaw_rate,
        -sr * pitch_rate + cr * cp * yaw_rate,
    )


def euler_rates_from_body_rates(roll_rad: float, pitch_rad: float, p: float, q: float, r: float) -> Vec3:
    """ZYX Euler-angle rates of a body angular velocity; singular at pitch = +-pi/2 (divides by cos pitch)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    a = (sr * q + cr * r) / cp
    return (p + sp * a, cr * q - sr * r, a)
