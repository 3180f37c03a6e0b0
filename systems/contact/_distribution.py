"""Contact distributions from a ``MultibodyPlant``'s contact results, one output port per body pair.

For each configured :class:`ContactPair` the :class:`ContactDistributions` system outputs the
15-vector of ``docs/ports.md`` (the contact distribution of [1]_)::

    [active, normal_force_N, area_m2, mean (3), cov (3x3 row-major)]

- Hydroelastic contact [2]_: the points are the centroids ``c_f`` of the contact-surface polygons
  (or triangles), weighted by ``p_f A_f`` (pressure at the centroid x face area, newtons); mean
  and covariance are the weighted moments (:func:`systems.contact.weighted_row`, pooled over the
  surfaces of a pair by :func:`systems.contact.pool_surface_rows`), so the covariance describes
  the spread of the pressure over the patch (it omits the within-face spread, ``h^2/12`` for
  faces of size ``h``); ``area = sum_f A_f``.
  ``normal_force = F_Ac_W . n``: the contact solver's total force on the patch (elastic +
  damping) projected on the patch's pressure-weighted mean normal ``n`` (friction excluded). Not
  ``sum_f p_f A_f``: that geometric pressure integral can differ from the force the discrete
  solver applies (its per-face force model differs from the pressure field sampled at the
  reported configuration).
- Point contact (the ``hydroelastic_with_fallback`` pairs): a point mass at the contact point with
  weight and force equal to the normal force ``|f_Bc_W . n|``; its area counts as 0.
- Several surfaces of one pair (e.g. a body with two collision geometries) are pooled.
- No contact: all 15 numbers are 0 (never NaN).

Mean and covariance are expressed in the pair's frame: the frame of ``body_b`` by default, the world
with ``frame="world"``, or any named body's frame. Poses come from the ``query_object`` input
(connect the ``SceneGraph``'s query output: one pose per frame of an active pair, instead of the
plant's whole list of body poses); it may stay unconnected if every pair uses ``frame="world"``.

:class:`systems.contact.PinContactForce` is the light sibling: the net contact force (3)
on one body (the tactile pin), one ``F_Ac_W`` per surface, for the vibration sensor.

Two extraction paths. pydrake exposes no bulk accessor for contact-surface faces: reading them
one by one from ``ContactResults`` takes three pybind calls per face (``centroid``, ``area``,
pressure ``EvaluateCartesian``). :func:`add_contact_distributions` therefore also adds Drake's C++
``ContactResultsToLcmSystem`` and feeds its message to the ``contact_results_lcm`` input that
``bulk=True`` declares: one C++ serialisation, then one compiled pass over the message bytes
(:func:`systems.contact.message_surface_rows`) reduces every wanted surface to its moments, and
one compiled call pools them per pair (:func:`systems.contact.pool_surface_rows`). With
``bulk=False`` the face-by-face path reads the faces and pools them with the same functions.
The two paths give the same means, covariances and areas up to rounding; their normal forces
differ slightly, because the face-by-face path takes the patch normal from its ``_NORMAL_FACES``
most loaded faces (to save pybind calls) and the bulk path from all faces.
All pairs share one pass through a cache entry, so evaluating every output costs one extraction;
``update_period`` samples it less often.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Chapter 3.
.. [2] R. Elandt, E. Drumwright, M. Sherman and A. Ruina, "A pressure field model for fast,
   robust approximation of net contact force and moment between nominally rigid objects",
   IROS 2019.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject, SceneGraph
from pydrake.multibody.plant import ContactResults, ContactResultsToLcmSystem, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    LeafSystem,
    ValueProducer,
)

from models.contact_kernel import (
    CONTACT_DISTRIBUTION_SIZE,
)
from systems.contact._hydroelastic_faces import read_surface_faces
from systems.contact._message import body_name_table, message_surface_rows
from systems.contact._moments import MAX_PAIRS, ROW_SIZE, pool_surface_rows, weighted_row
from systems.contact._pairs import WORLD_FRAME, ContactPair, _resolve_side, resolve_body

try:  # pydrake's C++ serializer of the contact-results LCM message (one call -> bytes)
    from drake import lcmt_contact_results_for_viz
    from pydrake.systems.lcm import _Serializer_

    _LCM_SERIALIZER = _Serializer_[lcmt_contact_results_for_viz]
except (ImportError, KeyError, TypeError):  # pragma: no cover - other pydrake builds
    _LCM_SERIALIZER = None

__all__ = ["ContactDistributions", "add_contact_distributions"]

_NORMAL_FACES = 8  # faces read to find a patch's mean normal


class ContactDistributions(LeafSystem):
    """Contact distributions (a Gaussian over the contact patch) for configured body pairs.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalised plant (registered with a SceneGraph) whose contact results are read.
    pairs : sequence of ContactPair
        The pairs; names must be unique.
    update_period : float or None
        ``None`` (default): outputs are computed from the current contact results whenever they are
        evaluated (once per context change, shared by all ports). A period in seconds (e.g. 0.005):
        the distributions are sampled by a periodic discrete update and held in the discrete state
        (``n_pairs x 15`` numbers), so a plant stepping faster pays the extraction only every
        ``update_period`` (outputs lag by up to one period).
    name : str
        System name (unique within a diagram: give a second instance another name).
    bulk : bool
        Declare the ``contact_results_lcm`` input (which must then be connected) and decode the
        hydroelastic faces from it in one compiled pass; ``False`` reads them face by face from
        ``contact_results``. :func:`add_contact_distributions` wires either.

    Ports
    -----
    Inputs ``contact_results`` (abstract ``ContactResults``), ``query_object`` (abstract, the
    ``SceneGraph``'s query output; for the pair frames) and, with ``bulk``, ``contact_results_lcm``
    (the ``ContactResultsToLcmSystem`` message). One output ``contact.<pair name>`` (15) per pair.

    Raises
    ------
    ValueError
        For an unknown or ambiguous body name (named in the message), a duplicate pair name, a
        pair whose bodies are equal, a pair body without collision geometry, more than 62 pairs,
        or a non-positive ``update_period``.

    Examples
    --------
    A compliant 10 cm box of 1 kg resting on a rigid ground for 0.3 s:

    >>> from pydrake.geometry import (AddCompliantHydroelasticProperties,
    ...     AddRigidHydroelasticProperties, Box, ProximityProperties)
    >>> from pydrake.math import RigidTransform
    >>> from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    >>> from pydrake.multibody.tree import SpatialInertia
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from systems.contact import ContactPair, add_contact_distributions
    >>> builder = DiagramBuilder()
    >>> plant, _ = AddMultibodyPlant(
    ...     MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder)
    >>> box = plant.AddRigidBody("box", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    >>> soft, hard = ProximityProperties(), ProximityProperties()
    >>> AddCompliantHydroelasticProperties(0.01, 1e6, soft)
    >>> AddRigidHydroelasticProperties(hard)
    >>> _ = plant.RegisterCollisionGeometry(box, RigidTransform(), Box(0.1, 0.1, 0.1), "box", soft)
    >>> _ = plant.RegisterCollisionGeometry(
    ...     plant.world_body(), RigidTransform([0, 0, -0.05]), Box(1, 1, 0.1), "ground", hard)
    >>> plant.Finalize()
    >>> plant.SetDefaultFloatingBaseBodyPose(box, RigidTransform([0, 0, 0.0495]))
    >>> pair = ContactPair("box.ground", body_a="box", body_b="world", frame="world")
    >>> contacts = add_contact_distributions(builder, plant, [pair])
    >>> diagram = builder.Build()
    >>> simulator = Simulator(diagram)
    >>> _ = simulator.AdvanceTo(0.3)
    >>> port = contacts.get_pair_output_port("box.ground")
    >>> port.get_name(), port.size()
    ('contact.box.ground', 15)
    >>> d = port.Eval(contacts.GetMyContextFromRoot(simulator.get_context()))
    >>> print(f"active {d[0]:.0f}, force {d[1]:.2f} N, area {d[2] * 1e4:.0f} cm^2")
    active 1, force 9.81 N, area 100 cm^2
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        pairs: Sequence[ContactPair],
        update_period: float | None = None,
        name: str = "contact_distributions",
        bulk: bool = False,
    ):
        super().__init__()
        if update_period is not None and not (
            np.isfinite(update_period) and update_period > 0
        ):
            raise ValueError(f"update_period must be None or > 0 s, got {update_period!r}")
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before building ContactDistributions")
        pairs = list(pairs)
        if not pairs:
            raise ValueError("pairs must hold at least one ContactPair")
        names = [p.name for p in pairs]
        if len(set(names)) != len(names):
            raise ValueError(f"pair names must be unique, got {names}")
        if len(pairs) > MAX_PAIRS:
            raise ValueError(f"pairs: at most {MAX_PAIRS} pairs per system, got {len(pairs)}")
        self._pairs = pairs
        # bit k of a mask: the contact belongs to pair k; by geometry-id pair (face-by-face path)
        # and by body-index pair (bulk path and point contacts), both orders
        self._geometry_masks: dict[tuple[int, int], int] = {}
        self._pair_masks = np.zeros((plant.num_bodies(), plant.num_bodies()), dtype=np.int64)
        frame_ids = []
        for k, pair in enumerate(pairs):
            side_a = _resolve_side(plant, pair.body_a, f"pair {pair.name!r} body_a")
            side_b = _resolve_side(plant, pair.body_b, f"pair {pair.name!r} body_b")
            common = {int(x.index()) for x in side_a} & {int(x.index()) for x in side_b}
            if common:
                raise ValueError(f"pair {pair.name!r}: body_a and body_b share a body")
            geoms = {}
            for body in side_a + side_b:
                geoms[int(body.index())] = [
                    g.get_value() for g in plant.GetCollisionGeometriesForBody(body)
                ]
                if not geoms[int(body.index())]:
                    raise ValueError(
                        f"pair {pair.name!r}: body {body.name()!r} has no collision geometry"
                    )
            bit = 1 << k
            for a in side_a:
                for b in side_b:
                    ia, ib = int(a.index()), int(b.index())
                    for i in geoms[ia]:
                        for j in geoms[ib]:
                            for key in ((i, j), (j, i)):
                                self._geometry_masks[key] = self._geometry_masks.get(key, 0) | bit
                    self._pair_masks[ia, ib] |= bit
                    self._pair_masks[ib, ia] |= bit
            if pair.frame == WORLD_FRAME:
                frame_ids.append(None)
            else:
                body = side_b[0] if pair.frame is None else resolve_body(
                    plant, pair.frame, f"pair {pair.name!r} frame"
                )
                frame_ids.append(plant.GetBodyFrameIdOrThrow(body.index()))
        # pairs whose frame is a body: (pair index, geometry frame id); identity poses otherwise
        self._framed = [(k, f) for k, f in enumerate(frame_ids) if f is not None]
        self._framed_mask = sum(1 << k for k, _ in self._framed)
        self._world_frames = np.tile(np.eye(4), (len(pairs), 1, 1))
        names = body_name_table(
            [
                (plant.GetModelInstanceName(body.model_instance()), body.name())
                for body in (plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()))
            ]
        )
        self._decode_tables = (*names, self._pair_masks)
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._serializer = None
        self._lcm_port = None
        if bulk:
            if _LCM_SERIALIZER is None:  # pragma: no cover - other pydrake builds
                raise ValueError("bulk=True needs pydrake's contact-results LCM serializer")
            self._serializer = _LCM_SERIALIZER()
            self._lcm_port = self.DeclareAbstractInputPort(
                "contact_results_lcm", self._serializer.CreateDefaultValue()
            )
        self._query_port = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self._compile_kernels()
        n = len(pairs)
        self._cache = self.DeclareCacheEntry(
            "contact distributions of all pairs",
            ValueProducer(
                allocate=AbstractValue.Make(np.zeros((n, CONTACT_DISTRIBUTION_SIZE))).Clone,
                calc=self._calc_all,
            ),
            prerequisites_of_calc={
                self.input_port_ticket(port.get_index())
                for port in (self._contact_port, self._query_port, self._lcm_port)
                if port is not None
            },
        )
        self._update_period = update_period
        if update_period is None:
            for k, pair in enumerate(pairs):
                self.DeclareVectorOutputPort(
                    f"contact.{pair.name}",
                    CONTACT_DISTRIBUTION_SIZE,
                    lambda context, output, k=k: output.SetFromVector(
                        self._cache.Eval(context)[k]
                    ),
                    prerequisites_of_calc={self._cache.ticket()},
                )
        else:
            size = CONTACT_DISTRIBUTION_SIZE
            self._state_index = self.DeclareDiscreteState(n * size)
            self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._sample)
            for k, pair in enumerate(pairs):
                self.DeclareVectorOutputPort(
                    f"contact.{pair.name}",
                    size,
                    lambda context, output, k=k: output.SetFromVector(
                        context.get_discrete_state(self._state_index).value()[
                            k * size : (k + 1) * size
                        ]
                    ),
                    prerequisites_of_calc={self.xd_ticket()},
                )
        self.set_name(name)

    @property
    def pairs(self) -> list[ContactPair]:
        """The configured pairs, in output-port order."""
        return list(self._pairs)

    def get_contact_results_input_port(self):
        """The ``contact_results`` input (abstract ``ContactResults``)."""
        return self._contact_port

    def get_query_object_input_port(self):
        """The ``query_object`` input (abstract ``QueryObject``, for the pair frames)."""
        return self._query_port

    def get_contact_results_lcm_input_port(self):
        """The bulk input (``ContactResultsToLcmSystem``'s message); ``None`` without ``bulk``."""
        return self._lcm_port

    def get_pair_output_port(self, name: str):
        """The ``contact.<name>`` output port; ``ValueError`` naming ``name`` if unknown."""
        port_name = f"contact.{name}"
        if not self.HasOutputPort(port_name):
            known = [p.name for p in self._pairs]
            raise ValueError(f"no contact pair named {name!r}; pairs: {known}")
        return self.GetOutputPort(port_name)

    # ------------------------------------------------------------------ extraction
    def _compile_kernels(self) -> None:
        """Compile the numba kernels now (or load them from numba's cache).

        They are called with the argument types of a simulation, so that the first simulated
        step does not pay for the compilation.
        """
        rows, masks = np.zeros((0, ROW_SIZE)), np.zeros(0, dtype=np.int64)
        if self._serializer is not None:  # an empty message: fingerprint, time, no contacts
            rows, masks, _, _ = message_surface_rows(
                np.frombuffer(bytes(24), np.uint8), *self._decode_tables
            )
        else:
            weighted_row(np.zeros((1, 3)), np.ones(1), 0.0, 0.0, np.empty(ROW_SIZE))
        pool_surface_rows(rows, masks, self._world_frames.copy())

    def _rows_from_surfaces(self, results) -> tuple[np.ndarray, np.ndarray]:
        """Surface rows read face by face from ``ContactResults`` (3 pybind calls per face)."""
        rows, masks = [], []
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            ids = (surface.id_M().get_value(), surface.id_N().get_value())
            mask = self._geometry_masks.get(ids)
            if not mask or surface.num_faces() == 0:
                continue
            P, areas, pressure = read_surface_faces(surface)
            w = np.maximum(pressure, 0.0) * areas
            row = np.empty(ROW_SIZE)
            weighted_row(P, w, float(areas.sum()), _normal_force(info.F_Ac_W().translational(),
                                                                 surface, w), row)
            rows.append(row)
            masks.append(mask)
        return np.array(rows).reshape(len(rows), ROW_SIZE), np.array(masks, dtype=np.int64)

    def _point_rows(self, results) -> tuple[np.ndarray, np.ndarray]:
        """Rows of the point contacts (``hydroelastic_with_fallback`` pairs): one point each."""
        rows, masks = [], []
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            mask = self._pair_masks[int(info.bodyA_index()), int(info.bodyB_index())]
            if not mask:
                continue
            fn = abs(float(info.contact_force() @ info.point_pair().nhat_BA_W))
            row = np.zeros(ROW_SIZE)
            row[[0, 2, 3]] = 1.0, fn, fn
            row[4:7] = info.contact_point()
            rows.append(row)
            masks.append(mask)
        return np.array(rows).reshape(len(rows), ROW_SIZE), np.array(masks, dtype=np.int64)

    def _frames(self, context: Context, active: int) -> np.ndarray:
        """Pair frame poses ``X_WF`` (K, 4, 4); only those of pairs in ``active`` are read."""
        X_WF = self._world_frames.copy()
        if not active & self._framed_mask:
            return X_WF
        query = self._query_port.Eval(context)
        read: dict = {}
        for k, frame_id in self._framed:
            if (active >> k) & 1:
                X = read.get(frame_id)
                if X is None:
                    X = read[frame_id] = query.GetPoseInWorld(frame_id).GetAsMatrix4()
                X_WF[k] = X
        return X_WF

    def _sample(self, context: Context, discrete_state) -> None:
        discrete_state.set_value(self._state_index, self._cache.Eval(context).ravel())

    def _calc_all(self, context: Context, value: AbstractValue) -> None:
        value.set_value(self.compute(context))

    def compute(self, context: Context) -> np.ndarray:
        """All pairs' 15-vectors, shape (n_pairs, 15), from this system's context."""
        results = None
        if self._serializer is not None:
            buf = self._serializer.Serialize(self._lcm_port.EvalAbstract(context))
            rows, masks, active, n_point = message_surface_rows(
                np.frombuffer(buf, np.uint8), *self._decode_tables
            )
            if n_point:
                results = self._contact_port.Eval(context)
        else:
            results = self._contact_port.Eval(context)
            rows, masks = self._rows_from_surfaces(results)
            active = int(np.bitwise_or.reduce(masks)) if len(masks) else 0
        if results is not None and results.num_point_pair_contacts():
            point_rows, point_masks = self._point_rows(results)
            rows = np.concatenate([rows, point_rows])
            masks = np.concatenate([masks, point_masks])
            active |= int(np.bitwise_or.reduce(point_masks)) if len(point_masks) else 0
        return pool_surface_rows(rows, masks, self._frames(context, active))


def _normal_force(f_Ac_W: np.ndarray, surface, weights: np.ndarray) -> float:
    """``F_Ac_W . n``, ``n`` the unit pressure-weighted mean normal of the most loaded faces.

    Face normals point out of N into M and ``F_Ac_W`` acts on M's body, so a pushing contact gives
    a positive value. Only the ``_NORMAL_FACES`` faces with the largest ``p A`` are read (the mean
    normal of a patch is dominated by them; exact for flat patches).
    """
    nf = len(weights)
    if nf > _NORMAL_FACES:
        faces = np.argpartition(weights, nf - _NORMAL_FACES)[nf - _NORMAL_FACES :]
    else:
        faces = np.arange(nf)
    normals = np.array([surface.face_normal(int(f)) for f in faces]).reshape(len(faces), 3)
    n = weights[faces] @ normals
    norm = float(np.linalg.norm(n))
    if not norm > 0:
        n = normals.sum(axis=0)
        norm = float(np.linalg.norm(n))
        if not norm > 0:
            return 0.0
    return float(f_Ac_W @ n) / norm


def add_contact_distributions(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    pairs: Sequence[ContactPair],
    update_period: float | None = None,
    bulk: bool = True,
    name: str = "contact_distributions",
    scene_graph: SceneGraph | None = None,
) -> ContactDistributions:
    """Add a :class:`ContactDistributions` to ``builder`` and connect it to ``plant``'s outputs.

    With ``bulk`` (default) a ``ContactResultsToLcmSystem`` is added too and feeds the
    ``contact_results_lcm`` input, so hydroelastic faces are decoded in one compiled pass instead
    of face by face. ``name`` is the system's name (unique within the diagram). ``scene_graph``
    (whose query output feeds the pair frames) defaults to the builder's only ``SceneGraph``.

    Raises
    ------
    ValueError
        When ``scene_graph`` is not given and the builder holds no ``SceneGraph`` or several.
    """
    if scene_graph is None:
        graphs = [s for s in builder.GetSystems() if isinstance(s, SceneGraph)]
        if len(graphs) != 1:
            raise ValueError(
                f"scene_graph: the builder holds {len(graphs)} SceneGraphs; pass the plant's"
            )
        scene_graph = graphs[0]
    bulk = bulk and _LCM_SERIALIZER is not None
    system = builder.AddSystem(ContactDistributions(plant, pairs, update_period, name, bulk))
    builder.Connect(
        plant.get_contact_results_output_port(), system.get_contact_results_input_port()
    )
    builder.Connect(scene_graph.get_query_output_port(), system.get_query_object_input_port())
    if bulk:
        name = f"{plant.get_name()}.contact_results_to_lcm"
        existing = [sys for sys in builder.GetSystems() if sys.get_name() == name]
        if existing:  # one conversion per plant, shared by every ContactDistributions
            to_lcm = existing[0]
        else:
            to_lcm = builder.AddSystem(ContactResultsToLcmSystem(plant))
            to_lcm.set_name(name)
            builder.Connect(plant.get_contact_results_output_port(), to_lcm.get_input_port())
        builder.Connect(to_lcm.get_output_port(), system.get_contact_results_lcm_input_port())
    return system
