"""Free rigid boxes (the objects the hands grasp) as generated SDFormat.

A box is one body whose frame is at its centre (x depth, y width between the two hands, z height),
with the inertia of a uniform solid box and hydroelastic contact: compliant by default, so it makes
compliant-rigid contact with the table and compliant-compliant contact with the hands' pads.

Frames ``face_pos_x`` ... ``face_neg_z`` sit at the centre of each face with +z pointing out of the
box, so a hand's ``palm_contact`` frame can be aligned against one with a half-turn about x.

Default box and variants (size in m, mass in kg, Coulomb friction):

=========  =================  ====  ====
variant    size (x, y, z)     mass  mu
=========  =================  ====  ====
medium     0.20, 0.30, 0.15   1.0   0.6
small      0.15, 0.24, 0.12   0.5   0.6
heavy      0.20, 0.30, 0.15   1.5   0.6
slippery   0.20, 0.30, 0.15   1.0   0.3
=========  =================  ====  ====

mu 0.6 is cardboard on rubber / wood, 0.3 a glossy coated box. Drake combines two friction
coefficients as 2 mu1 mu2 / (mu1 + mu2): with the hand pads (mu 1.0) a 1 kg box needs about 6.5 N of
squeeze per hand to lift (10.7 N when slippery).
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from models.validation import check_array, check_positive
from sdf import cache_dir

__all__ = [
    "BOX_VARIANTS",
    "DEFAULT_BOX_SIZE",
    "BoxSpec",
    "box_inertia",
    "make_box_sdf",
    "write_box_sdf",
]

#: Default box size (x depth, y width between the hands, z height), metres.
DEFAULT_BOX_SIZE: tuple[float, float, float] = (0.20, 0.30, 0.15)

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class BoxSpec:
    """Parameters of a box; ``make_box_sdf(**asdict(spec))`` builds it.

    Attributes
    ----------
    size : tuple of 3 float
        Edge lengths (x, y, z) in metres.
    mass : float
        Mass in kg.
    mu : float
        Coulomb friction coefficient (static = dynamic).
    compliant : bool
        Compliant (True) or rigid (False) hydroelastic.
    modulus : float
        Hydroelastic modulus in Pa (compliant only).
    """

    size: tuple[float, float, float] = DEFAULT_BOX_SIZE
    mass: float = 1.0
    mu: float = 0.6
    compliant: bool = True
    modulus: float = 5.0e6

    def kwargs(self) -> dict:
        """The keyword arguments of :func:`make_box_sdf` / :func:`write_box_sdf`."""
        return asdict(self)


#: Named box variants (size / mass / friction).
BOX_VARIANTS: dict[str, BoxSpec] = {
    "medium": BoxSpec(),
    "small": BoxSpec(size=(0.15, 0.24, 0.12), mass=0.5),
    "heavy": BoxSpec(mass=1.5),
    "slippery": BoxSpec(mu=0.3),
}


def box_inertia(size, mass: float) -> np.ndarray:
    """Principal moments of inertia of a uniform solid box about its centre.

    Parameters
    ----------
    size : array_like, shape (3,)
        Edge lengths (x, y, z), metres.
    mass : float
        Mass, kg.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``[Ixx, Iyy, Izz]`` in kg m^2, ``Ixx = m (y^2 + z^2) / 12`` etc.
    """
    size = check_array(size, "size", shape=(3,))
    check_positive(size, "size")
    mass = float(check_positive(mass, "mass"))
    sq = size**2
    return mass / 12.0 * np.array([sq[1] + sq[2], sq[0] + sq[2], sq[0] + sq[1]])


def make_box_sdf(
    size=DEFAULT_BOX_SIZE,
    mass: float = 1.0,
    mu: float = 0.6,
    name: str = "box",
    compliant: bool = True,
    modulus: float = 5.0e6,
    relaxation_time: float = 0.05,
    color=(0.72, 0.55, 0.36, 1.0),
) -> str:
    """SDFormat text of a free box.

    Parameters
    ----------
    size : array_like, shape (3,)
        Edge lengths (x depth, y width, z height), metres.
    mass : float
        Mass, kg.
    mu : float
        Coulomb friction (static = dynamic).
    name : str
        Model and body name (an identifier: letters, digits, underscores).
    compliant : bool
        ``True``: compliant hydroelastic box with ``modulus``; ``False``: rigid hydroelastic.
    modulus : float
        Hydroelastic modulus in Pa (1e6-1e7: a stiff cardboard / plastic box). With 5e6 a 1 kg
        box of 0.2 x 0.3 m footprint rests 8 um deep in the rigid table (measured).
    relaxation_time : float
        SAP linear dissipation time scale, s.
    color : sequence of 4 float
        Visual RGBA.

    Returns
    -------
    str
        The SDFormat 1.9 document.

    Raises
    ------
    ValueError
        If a parameter has the wrong shape or is not positive, or ``name`` is not an identifier.
    """
    size = check_array(size, "size", shape=(3,))
    check_positive(size, "size")
    inertia = box_inertia(size, mass)
    mass = float(check_positive(mass, "mass"))
    mu = float(check_positive(mu, "mu"))
    modulus = float(check_positive(modulus, "modulus"))
    relaxation_time = float(check_positive(relaxation_time, "relaxation_time", allow_zero=True))
    color = check_array(color, "color", shape=(4,))
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name must be an identifier (letters, digits, _), got {name!r}")
    sx, sy, sz = (f"{v:.6g}" for v in size)
    rgba = " ".join(f"{c:.3g}" for c in color)
    if compliant:
        hydro = (
            "<drake:compliant_hydroelastic/>\n"
            f"          <drake:hydroelastic_modulus>{modulus:.6g}</drake:hydroelastic_modulus>\n"
            # a box's compliant mesh is fixed by Drake; the hint is required and harmless
            f"          <drake:mesh_resolution_hint>{min(size) / 2:.6g}"
            "</drake:mesh_resolution_hint>"
        )
    else:
        hydro = "<drake:rigid_hydroelastic/>"
    faces = []
    # (frame name, position of the face centre, roll-pitch-yaw turning +z out of the face)
    half = size / 2
    for axis, label in enumerate("xyz"):
        for sign, tag in ((1, "pos"), (-1, "neg")):
            p = np.zeros(3)
            p[axis] = sign * half[axis]
            rpy = {
                ("x", 1): (0, np.pi / 2, 0),
                ("x", -1): (0, -np.pi / 2, 0),
                ("y", 1): (-np.pi / 2, 0, 0),
                ("y", -1): (np.pi / 2, 0, 0),
                ("z", 1): (0, 0, 0),
                ("z", -1): (np.pi, 0, 0),
            }[(label, sign)]
            pose = " ".join(f"{v:.17g}" for v in (*p, *rpy))
            faces.append(
                f'    <frame name="face_{tag}_{label}" attached_to="{name}">\n'
                f'      <pose relative_to="{name}">{pose}</pose>\n'
                "    </frame>"
            )
    faces_text = "\n".join(faces)
    kind = f"compliant (E = {modulus:g} Pa)" if compliant else "rigid"
    return f"""<?xml version="1.0"?>
<!-- Generated by sdf/objects.py: a uniform {size[0]:g} x {size[1]:g} x {size[2]:g} m box of
     {mass:g} kg, mu = {mu:g}, {kind}
     hydroelastic. Body frame at the box centre. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{name}">
    <link name="{name}">
      <inertial>
        <mass>{mass:.9g}</mass>
        <inertia>
          <ixx>{inertia[0]:.9g}</ixx><iyy>{inertia[1]:.9g}</iyy><izz>{inertia[2]:.9g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <visual name="{name}_visual">
        <geometry><box><size>{sx} {sy} {sz}</size></box></geometry>
        <material><diffuse>{rgba}</diffuse></material>
      </visual>
      <collision name="{name}_collision">
        <geometry><box><size>{sx} {sy} {sz}</size></box></geometry>
        <drake:proximity_properties>
          {hydro}
          <drake:relaxation_time>{relaxation_time:.6g}</drake:relaxation_time>
          <drake:mu_dynamic>{mu:.6g}</drake:mu_dynamic>
          <drake:mu_static>{mu:.6g}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
{faces_text}
  </model>
</sdf>
"""


def write_box_sdf(directory: str | Path | None = None, **kwargs) -> Path:
    """Write :func:`make_box_sdf` ``(**kwargs)`` into the cache and return the file's path.

    The file name is ``<name>_<hash>.sdf``, keyed by the SDF text, so equal boxes share a file
    and an existing file is reused, not rewritten.

    Parameters
    ----------
    directory : str or Path, optional
        Where to write; default :func:`sdf.cache_dir`.
    **kwargs
        Arguments of :func:`make_box_sdf`.

    Returns
    -------
    pathlib.Path
        The SDF file.
    """
    text = make_box_sdf(**kwargs)
    name = kwargs.get("name", "box")
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    out_dir = Path(directory) if directory is not None else cache_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}_{digest}.sdf"
    if not path.exists():
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        tmp.replace(path)  # atomic: parallel writers never see a half-written file
    return path

