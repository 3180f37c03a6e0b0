"""ContactDistributions on small plants built here: a compliant box on a rigid table, a compliant
ball resting on the box's top face, and a point-contact (non-hydroelastic) pebble on the table."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from models.contact_kernel import ContactDistribution
from systems.contact import (
    ContactDistributions,
    ContactPair,
    add_contact_distributions,
    points_in_frame,
)

G = 9.81
M_BOX, M_BALL, M_PEBBLE = 1.0, 0.5, 0.2
BALL_XY = (0.02, -0.01)

_PROPS_MU = "<drake:mu_dynamic>0.8</drake:mu_dynamic><drake:mu_static>0.8</drake:mu_static>"


def _inertial(mass, i):
    return (
        f"<inertial><mass>{mass}</mass><inertia><ixx>{i}</ixx><iyy>{i}</iyy><izz>{i}</izz>"
        "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>"
    )


def scene_sdf(box_yaw: float = 0.0) -> str:
    return f"""<?xml version="1.0"?>
<sdf version="1.9"><model name="scene">
 <link name="table"><pose>0 0 -0.05 0 0 0</pose>
  <collision name="c"><geometry><box><size>0.6 0.6 0.1</size></box></geometry>
   <drake:proximity_properties><drake:rigid_hydroelastic/>{_PROPS_MU}</drake:proximity_properties>
  </collision></link>
 <joint name="table_weld" type="fixed"><parent>world</parent><child>table</child></joint>
 <link name="box"><pose>0 0 0.0499 0 0 {box_yaw}</pose>{_inertial(M_BOX, 0.00167)}
  <collision name="c"><geometry><box><size>0.1 0.1 0.1</size></box></geometry>
   <drake:proximity_properties><drake:compliant_hydroelastic/>
    <drake:hydroelastic_modulus>1e6</drake:hydroelastic_modulus>
    <drake:mesh_resolution_hint>0.02</drake:mesh_resolution_hint>{_PROPS_MU}
   </drake:proximity_properties></collision></link>
 <link name="ball"><pose>{BALL_XY[0]} {BALL_XY[1]} 0.1195 0 0 0</pose>{_inertial(M_BALL, 8e-5)}
  <collision name="c"><geometry><sphere><radius>0.02</radius></sphere></geometry>
   <drake:proximity_properties><drake:compliant_hydroelastic/>
    <drake:hydroelastic_modulus>1e6</drake:hydroelastic_modulus>
    <drake:mesh_resolution_hint>0.005</drake:mesh_resolution_hint>{_PROPS_MU}
   </drake:proximity_properties></collision></link>
 <link name="pebble"><pose>0.2 0.2 0.01 0 0 0</pose>{_inertial(M_PEBBLE, 1e-5)}
  <collision name="c"><geometry><sphere><radius>0.01</radius></sphere></geometry>
   <drake:proximity_properties>{_PROPS_MU}</drake:proximity_properties></collision></link>
</model></sdf>"""


PAIRS = [
    ContactPair("box.table", "table", "box"),  # expressed in the box frame
    ContactPair("ball.box", "ball", "box"),
    ContactPair("ball.box.world", "ball", "box", frame="world"),
    ContactPair("ball.table", "ball", "table"),  # never touches
    ContactPair("pebble.table", "pebble", "scene::table"),  # point contact, table frame
]


def build(box_yaw=0.0, pairs=PAIRS, update_period=None):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=1e-3,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )
    plant, _ = AddMultibodyPlant(config, builder)
    Parser(plant).AddModelsFromString(scene_sdf(box_yaw), "sdf")
    plant.Finalize()
    dist = add_contact_distributions(builder, plant, pairs, update_period)
    return builder.Build(), plant, dist


@pytest.fixture(scope="module")
def settled():
    """The scene after 0.6 s of settling (box yawed by 0.4 rad to exercise the frame change)."""
    diagram, plant, dist = build(box_yaw=0.4)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.6)
    root = sim.get_context()
    return diagram, plant, dist, root


def read(dist, root, name):
    ctx = dist.GetMyContextFromRoot(root)
    return ContactDistribution.from_vector(dist.get_pair_output_port(name).Eval(ctx))


def f_ac_w_normal(plant, root, body_a, body_b):
    """Total normal (z) force between two bodies from the plant's F_Ac_W, for flat contacts."""
    ctx = plant.GetMyContextFromRoot(root)
    cr = plant.get_contact_results_output_port().Eval(ctx)
    ga = {g.get_value() for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body_a))}
    gb = {g.get_value() for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body_b))}
    total = 0.0
    for i in range(cr.num_hydroelastic_contacts()):
        info = cr.hydroelastic_contact_info(i)
        s = info.contact_surface()
        ids = {s.id_M().get_value(), s.id_N().get_value()}
        if ids & ga and ids & gb:
            total += abs(info.F_Ac_W().translational()[2])
    return total


def loop_reference(plant, root, body_a, body_b, frame_body):
    """Pressure x area weighted moments of face centroids, with a plain loop (the slow way)."""
    ctx = plant.GetMyContextFromRoot(root)
    cr = plant.get_contact_results_output_port().Eval(ctx)
    ga = {g.get_value() for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body_a))}
    gb = {g.get_value() for g in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(body_b))}
    pts, w = [], []
    for i in range(cr.num_hydroelastic_contacts()):
        s = cr.hydroelastic_contact_info(i).contact_surface()
        ids = {s.id_M().get_value(), s.id_N().get_value()}
        if not (ids & ga and ids & gb):
            continue
        for f in range(s.num_faces()):
            c = s.centroid(f)
            pts.append(c)
            w.append(s.area(f) * s.poly_e_MN().EvaluateCartesian(f, c))
    X_WF = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(frame_body))
    pts_F = np.array([X_WF.inverse() @ p for p in pts])
    w = np.array(w)
    mean = np.average(pts_F, axis=0, weights=w)
    cov = np.cov(pts_F.T, aweights=w, bias=True)
    return mean, cov


def test_box_on_table_force_area_and_mean_on_bottom_face(settled):
    _, plant, dist, root = settled
    d = read(dist, root, "box.table")
    assert d.active
    weight = (M_BOX + M_BALL) * G
    assert d.normal_force == pytest.approx(weight, rel=0.05)
    assert d.normal_force == pytest.approx(f_ac_w_normal(plant, root, "box", "table"), rel=0.05)
    assert d.area == pytest.approx(0.01, rel=0.05)
    # box frame: the bottom face is z = -0.05; the ball sits off-centre, so the centre of pressure
    # is the combined centre of mass of box and ball, projected on the bottom face
    assert abs(d.mean[2] + 0.05) < 0.005
    ctx = plant.GetMyContextFromRoot(root)
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName("box"))
    p_WS = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName("ball")).translation()
    p_W_com = (M_BOX * X_WB.translation() + M_BALL * p_WS) / (M_BOX + M_BALL)
    p_B_com = X_WB.inverse() @ p_W_com
    assert np.linalg.norm(p_B_com[:2]) > 0.005  # the shift is real ...
    assert_allclose(d.mean[:2], p_B_com[:2], atol=0.002)  # ... and matched within 2 mm
    # a 10 cm square patch under near-uniform pressure: the variance of the face centroids is
    # 0.1^2/12 minus the within-face spread of the ~2-5 cm faces
    assert 0.6 * 0.1**2 / 12 < d.cov[0, 0] < 0.1**2 / 12
    assert 0.6 * 0.1**2 / 12 < d.cov[1, 1] < 0.1**2 / 12
    assert abs(d.cov[2, 2]) < 1e-6
    # and exactly the moments of a plain per-face loop over the plant's contact surface
    mean_ref, cov_ref = loop_reference(plant, root, "box", "table", frame_body="box")
    assert_allclose(d.mean, mean_ref, atol=1e-12)
    assert_allclose(d.cov, cov_ref, atol=1e-12)


def test_ball_on_box_mean_on_top_face_in_box_frame(settled):
    _, plant, dist, root = settled
    d = read(dist, root, "ball.box")
    assert d.active
    assert d.normal_force == pytest.approx(M_BALL * G, rel=0.05)
    assert d.normal_force == pytest.approx(f_ac_w_normal(plant, root, "ball", "box"), rel=0.05)
    # the ball's position in the box frame, projected on the top face z = +0.05
    ctx = plant.GetMyContextFromRoot(root)
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName("box"))
    X_WS = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName("ball"))
    p_BS = X_WB.inverse() @ X_WS.translation()
    assert abs(d.mean[2] - 0.05) < 0.005
    assert_allclose(d.mean[:2], p_BS[:2], atol=0.005)
    # the patch is a small disc: covariance is small, positive in-plane
    assert 0 < d.cov[0, 0] < 1e-4 and 0 < d.cov[1, 1] < 1e-4
    assert np.all(np.linalg.eigvalsh(d.cov) > -1e-12)


def test_world_frame_pair_is_the_rotated_box_frame_pair(settled):
    _, plant, dist, root = settled
    d_box = read(dist, root, "ball.box")
    d_world = read(dist, root, "ball.box.world")
    X_WB = plant.EvalBodyPoseInWorld(
        plant.GetMyContextFromRoot(root), plant.GetBodyByName("box")
    )
    R = X_WB.rotation().matrix()
    assert_allclose(d_world.mean, X_WB @ d_box.mean, atol=1e-12)
    assert_allclose(d_world.cov, R @ d_box.cov @ R.T, atol=1e-14)
    assert d_world.normal_force == d_box.normal_force


def test_empty_pair_is_explicit_zero(settled):
    _, _, dist, root = settled
    v = dist.get_pair_output_port("ball.table").Eval(dist.GetMyContextFromRoot(root))
    assert v.shape == (15,)
    assert np.all(v == 0.0)


def test_point_contact_fallback(settled):
    _, _, dist, root = settled
    d = read(dist, root, "pebble.table")
    assert d.active
    assert d.normal_force == pytest.approx(M_PEBBLE * G, rel=0.05)
    assert d.area == 0.0
    # table frame: its top face is z = +0.05; the pebble sits at (0.2, 0.2)
    assert abs(d.mean[2] - 0.05) < 0.005
    assert_allclose(d.mean[:2], [0.2, 0.2], atol=0.005)
    assert_allclose(d.cov, 0.0)


def test_before_contact_settles_no_nan_and_ports_named():
    diagram, plant, dist = build()
    ctx = diagram.CreateDefaultContext()
    names = [dist.get_output_port(i).get_name() for i in range(dist.num_output_ports())]
    assert names == [f"contact.{p.name}" for p in PAIRS]
    all_vectors = dist.compute(dist.GetMyContextFromRoot(ctx))
    assert all_vectors.shape == (len(PAIRS), 15)
    assert np.all(np.isfinite(all_vectors))


def test_bad_configuration_errors():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    Parser(plant).AddModelsFromString(scene_sdf(), "sdf")
    with pytest.raises(ValueError, match="finalized"):
        ContactDistributions(plant, PAIRS)
    plant.Finalize()
    with pytest.raises(ValueError, match="'left_palm'"):
        ContactDistributions(plant, [ContactPair("hand.box", "left_palm", "box")])
    with pytest.raises(ValueError, match="'nowhere'"):
        ContactDistributions(plant, [ContactPair("ball.box", "ball", "box", frame="nowhere")])
    with pytest.raises(ValueError, match="unknown model instance 'robot'"):
        ContactDistributions(plant, [ContactPair("ball.box", "robot::ball", "box")])
    with pytest.raises(ValueError, match="unique"):
        ContactDistributions(plant, [ContactPair("a", "ball", "box")] * 2)
    with pytest.raises(ValueError, match="share a body"):
        ContactDistributions(plant, [ContactPair("a", "ball", "ball")])
    with pytest.raises(ValueError, match="share a body"):
        ContactDistributions(plant, [ContactPair("a", ("ball", "box"), ("box",))])
    with pytest.raises(ValueError, match="'finger'"):
        ContactDistributions(plant, [ContactPair("a", ("ball", "finger"), "box")])
    with pytest.raises(ValueError, match="at least one body"):
        ContactDistributions(plant, [ContactPair("a", (), "box")])
    with pytest.raises(ValueError, match="no collision geometry"):
        ContactDistributions(plant, [ContactPair("a", "ball", "world")])
    with pytest.raises(ValueError, match="update_period"):
        ContactDistributions(plant, [ContactPair("a", "ball", "box")], update_period=0.0)
    with pytest.raises(ValueError, match="at most 62 pairs"):
        ContactDistributions(plant, [ContactPair(f"p{i}", "ball", "box") for i in range(63)])
    with pytest.raises(ValueError, match="scene_graph: the builder holds 0 SceneGraphs"):
        add_contact_distributions(DiagramBuilder(), plant, [ContactPair("a", "ball", "box")])
    dist = ContactDistributions(plant, [ContactPair("a", "ball", "box")])
    with pytest.raises(ValueError, match="'b'"):
        dist.get_pair_output_port("b")


def test_points_in_frame_matches_rigid_transform_inverse():
    # the frame change used inside compute()
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.1, -0.4, 0.2])
    p_W = np.array([[0.3, 0.1, -0.2], [0.0, 0.5, 0.7]])
    assert_allclose(points_in_frame(p_W, X), (X.inverse() @ p_W.T).T, atol=1e-15)


def test_sampled_variant_holds_the_last_sample(settled):
    """With update_period, outputs are the distributions sampled at the last period boundary."""
    _, _, dist_direct, root_direct = settled
    diagram, _, dist = build(box_yaw=0.4, update_period=0.005)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.6)  # a multiple of the period: the last sample was taken at t = 0.6
    ctx = dist.GetMyContextFromRoot(sim.get_context())
    for pair in ("box.table", "ball.box", "pebble.table"):
        held = dist.get_pair_output_port(pair).Eval(ctx)
        direct = dist_direct.get_pair_output_port(pair).Eval(
            dist_direct.GetMyContextFromRoot(root_direct)
        )
        assert held[0] == 1.0
        # same physics, sampled up to one 5 ms period earlier: forces and means agree closely
        assert held[1] == pytest.approx(direct[1], rel=0.02)
        assert_allclose(held[3:6], direct[3:6], atol=5e-4)
    assert np.all(dist.get_pair_output_port("ball.table").Eval(ctx) == 0.0)


def test_group_of_bodies_pools_their_contacts(settled):
    """("ball", "box") against the table: only the box touches the table, so the group equals
    box.table; (table, ball) against the box pools both of the box's contacts."""
    diagram, plant, _, root = settled
    group = ContactDistributions(plant, [
        ContactPair("ballbox.table", ("ball", "box"), "table", frame="box"),
        ContactPair("tableball.box", ("table", "ball"), "box"),
    ])
    ctx = group.CreateDefaultContext()
    pctx = plant.GetMyContextFromRoot(root)
    group.get_contact_results_input_port().FixValue(
        ctx, plant.get_contact_results_output_port().Eval(pctx))
    scene_graph = diagram.GetSubsystemByName("scene_graph")
    group.get_query_object_input_port().FixValue(
        ctx, scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root)))
    out = group.compute(ctx)
    box_table = read(settled[2], root, "box.table").to_vector()
    assert_allclose(out[0], box_table, rtol=1e-9, atol=1e-12)
    # pooled: force adds up (table pushes up with (M_BOX + M_BALL) g, ball down with M_BALL g)
    ball_box = read(settled[2], root, "ball.box")
    # (this system reads faces one by one: its patch normal uses the 8 most loaded faces)
    assert out[1][1] == pytest.approx(box_table[1] + ball_box.normal_force, rel=1e-3)
    assert out[1][2] == pytest.approx(box_table[2] + ball_box.area, rel=1e-9)
    # the pooled mean lies between the bottom (z = -0.05) and top (z = +0.05) faces
    assert -0.05 < out[1][5] < 0.05


def test_bulk_lcm_path_equals_face_by_face_path():
    """add_contact_distributions decodes faces in bulk from ContactResultsToLcmSystem's message;
    the face-by-face ContactResults path gives the same distributions."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap",
                                  contact_model="hydroelastic_with_fallback",
                                  contact_surface_representation="polygon")
    plant, _ = AddMultibodyPlant(config, builder)
    Parser(plant).AddModelsFromString(scene_sdf(0.4), "sdf")
    plant.Finalize()
    bulk = add_contact_distributions(builder, plant, PAIRS, bulk=True)
    faces = add_contact_distributions(builder, plant, PAIRS, bulk=False,
                                      name="contact_distributions_faces")
    assert faces.get_name() == "contact_distributions_faces"
    assert bulk.get_contact_results_lcm_input_port() is not None
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.3)
    root = sim.get_context()
    a = bulk.compute(bulk.GetMyContextFromRoot(root))
    b = faces.compute(faces.GetMyContextFromRoot(root))
    assert a[:, 0].sum() == 4  # box.table, ball.box (twice), pebble.table
    assert_allclose(a[:, [0, 2]], b[:, [0, 2]], rtol=1e-9)
    assert_allclose(a[:, 1], b[:, 1], rtol=1e-3)  # mean normal over all vs the 8 top faces
    assert_allclose(a[:, 3:6], b[:, 3:6], rtol=0, atol=1e-9)
    assert_allclose(a[:, 6:], b[:, 6:], rtol=0, atol=1e-12)
