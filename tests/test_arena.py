"""Walker, arena and their composition: the composed humanoid is the model built before the split."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ergorl.rates import PHYSICS_TIMESTEP_S
from ergorl.sim.arena import FLOOR_GEOM, Arena, add_scene, compose
from ergorl.sim.humanoid import build_humanoid, write_humanoid_xml
from ergorl.sim.scenes import Scene
from ergorl.sim.standing import synthetic_subject
from ergorl.sim.tables import BODY_NAMES, JOINT_NAMES, SOLE_GEOMS
from ergorl.sim.walker import build_walker

# The reference body as the single pre-split spec builder compiled it (commit cde991e).
PRE_SPLIT_BODY_MASS_KG = (
    0.0, 9.99559277955603, 12.011486772131242, 3.882264485976859, 1.4993313771110357, 0.999679915113501,
    0.4999739988433037, 1.4993313771110357, 0.999679915113501, 0.4999739988433037, 4.502291830083219,
    2.999749745280214, 0.99968715, 4.502291830083219, 2.999749745280214, 0.99968715)
PRE_SPLIT_GEOMS = (
    "floor", "pelvis", "upper_waist", "torso", "right_clavicle", "left_clavicle", "head", "right_upper_arm",
    "right_lower_arm", "right_hand", "left_upper_arm", "left_lower_arm", "left_hand", "right_thigh", "right_shin",
    "right_foot_sole", "left_thigh", "left_shin", "left_foot_sole")
PRE_SPLIT_SUMS = {"geom_size": 2.2955741834646917, "kp": 38100.0, "dof_damping": 1270.0,
                  "body_inertia": 0.8990078722164578}


def ceiling_scene() -> Scene:
    return Scene("low_clearance", 5.0, {"passage_start_x": 0.5, "passage_end_x": 2.5, "passage_centre_y": 0.0,
                                        "ceiling_height_m": 1.9})


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {name: getattr(model, name) for name in dir(model)
            if not name.startswith("_") and isinstance(getattr(model, name), np.ndarray)}


def test_composed_reference_body_equals_the_pre_split_model():
    model = build_humanoid(None).compile()
    assert (model.nq, model.nv, model.nu, model.nbody, model.njnt, model.nsite) == (35, 34, 28, 16, 29, 6)
    assert tuple(model.geom(i).name for i in range(model.ngeom)) == PRE_SPLIT_GEOMS
    assert tuple(model.body_mass) == PRE_SPLIT_BODY_MASS_KG  # bit for bit
    assert float(model.geom_size.sum()) == PRE_SPLIT_SUMS["geom_size"]
    assert float(model.actuator_gainprm[:, 0].sum()) == PRE_SPLIT_SUMS["kp"]
    # the pre-split model's joint damping is now the drives' kv (humanoid.damping_in_drive = 1)
    assert float(model.dof_damping.sum()) == 0.0
    assert float(-model.actuator_biasprm[:, 2].sum()) == PRE_SPLIT_SUMS["dof_damping"]
    assert float(model.body_inertia.sum()) == PRE_SPLIT_SUMS["body_inertia"]
    assert model.opt.timestep == PHYSICS_TIMESTEP_S
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_INVDISCRETE
    np.testing.assert_array_equal(model.opt.gravity, (0.0, 0.0, -9.81))


def test_walker_has_no_floor_and_default_options():
    walker = build_walker(None).compile()
    default = mujoco.MjModel.from_xml_string("<mujoco/>").opt
    assert FLOOR_GEOM not in [walker.geom(i).name for i in range(walker.ngeom)]
    assert walker.opt.timestep == default.timestep and walker.opt.integrator == default.integrator
    assert tuple(walker.body(i).name for i in range(1, walker.nbody)) == BODY_NAMES
    assert tuple(walker.actuator(i).name for i in range(walker.nu)) == JOINT_NAMES
    assert walker.ngeom == len(PRE_SPLIT_GEOMS) - 1


def test_arena_alone_is_floor_and_options():
    arena = Arena().spec().compile()
    assert arena.ngeom == 1 and arena.geom(0).name == FLOOR_GEOM and arena.nbody == 1
    assert arena.opt.timestep == PHYSICS_TIMESTEP_S


@pytest.mark.parametrize("subject", [None, synthetic_subject(1.82, 90.0, "male")], ids=["reference", "subject"])
def test_compose_equals_build_humanoid_and_keeps_the_walker(subject):
    walker = build_walker(subject)
    composed = compose(walker).compile()
    built = build_humanoid(subject).compile()
    a, b = model_arrays(composed), model_arrays(built)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert composed.geom(FLOOR_GEOM).id == 0  # world geoms compile first
    np.testing.assert_array_equal(walker.compile().body_mass, composed.body_mass)  # walker spec untouched
    assert walker.compile().ngeom == composed.ngeom - 1


def test_arena_options_are_the_arenas():
    slow = compose(build_walker(None), Arena(timestep_s=0.002, inverse_discrete=False)).compile()
    assert slow.opt.timestep == 0.002 and not slow.opt.enableflags & mujoco.mjtEnableBit.mjENBL_INVDISCRETE


def test_scene_composes_after_the_floor():
    scene = ceiling_scene()
    spec = compose(build_walker(None), scene=scene)
    model = spec.compile()
    assert model.geom("scene_ceiling").id == 1 and model.geom(FLOOR_GEOM).id == 0
    assert scene.clearance_geoms == ("scene_ceiling",)
    again = add_scene(build_humanoid(None), ceiling_scene()).compile()
    np.testing.assert_array_equal(again.geom_pos, model.geom_pos)


def test_written_file_is_the_composed_model(tmp_path):
    subject = synthetic_subject(1.6, 55.0, "female")
    loaded = mujoco.MjModel.from_xml_path(str(write_humanoid_xml(subject, tmp_path / "s.xml")))
    composed = compose(build_walker(subject)).compile()
    np.testing.assert_array_equal(loaded.body_mass, composed.body_mass)  # masses at full precision
    assert loaded.opt.timestep == composed.opt.timestep
    np.testing.assert_allclose(loaded.geom_size, composed.geom_size, rtol=1e-5)  # the rest at MJCF's 6 digits
    assert [loaded.geom(g).id for g in SOLE_GEOMS] == [composed.geom(g).id for g in SOLE_GEOMS]
