"""Write a UCS case in the input format of the reference implementation (Kratos DEMApplication).

Pure Python (no Kratos import): called by ``benchmarks/vs_reference.py`` with the SAME packing and
parameters that nldem uses. Files written into ``case_dir`` (problem name ``ucs``):

    ucsDEM.mdpa               spheres: SphericContinuumParticle3D, RADIUS, COHESIVE_GROUP 1
    ucsDEM_FEM_boundary.mdpa  two rigid square plates (RigidFace3D3N), prescribed LINEAR_VELOCITY
    MaterialsDEM.json         particle / wall materials, the particle-particle and particle-wall laws
    ProjectParametersDEM.json solver options (continuum strategy, Poisson + shear options, Δt, T)

Every mapped setting is documented in ``benchmarks/PEERS.md``. Written from the public input
format (the DEMApplication's default-parameter file and test inputs); no reference code is copied.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

PROBLEM = "ucs"


def _plate(z, half, n, node0, cond0, prop):
    """Nodes and triangles of a square plate (2·half wide, n×n cells) at height z."""
    xs = np.linspace(-half, half, n + 1)
    nodes, conds = [], []
    ids = {}
    k = node0
    for j, y in enumerate(xs):
        for i, x in enumerate(xs):
            ids[i, j] = k
            nodes.append((k, x, y, z))
            k += 1
    c = cond0
    for j in range(n):
        for i in range(n):
            a, b, cc, d = ids[i, j], ids[i + 1, j], ids[i + 1, j + 1], ids[i, j + 1]
            conds.append((c, prop, a, b, cc))
            conds.append((c + 1, prop, a, cc, d))
            c += 2
    return nodes, conds


def write_case(case_dir, x, r, *, young, poisson, density, tensile_strength, friction,
               wall_friction, restitution, velocity, time_step, final_time, search_tolerance,
               graph_every=20, plate_cells=4, sigma_scale=1.0,
               rotational_moment_coefficient=0.0):
    """Write the four input files; return a dict of what was written (for the report).

    ``sigma_scale`` multiplies the strengths written to CONTACT_SIGMA_MIN / CONTACT_TAU_ZERO /
    INTERNAL_COHESION: 1.0 writes Pa (what the installed 10.4.4 binary reads, see PEERS.md).
    """
    case = Path(case_dir)
    case.mkdir(parents=True, exist_ok=True)
    x = np.asarray(x, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    n = len(r)
    zlo = float(np.min(x[:, 2] - r))
    zhi = float(np.max(x[:, 2] + r))
    half = 1.2 * float(np.max(np.abs(x[:, :2])) + np.max(r))  # plate half-width [m]

    # ---- spheres ------------------------------------------------------------------------
    L = ["Begin ModelPartData", "End ModelPartData", "", "Begin Properties 0", "End Properties", "",
         "Begin Nodes"]
    L += ["%d %.15g %.15g %.15g" % (i + 1, *x[i]) for i in range(n)]
    L += ["End Nodes", "", "Begin Elements SphericContinuumParticle3D"]
    L += ["%d 0 %d" % (i + 1, i + 1) for i in range(n)]
    L += ["End Elements", "", "Begin NodalData RADIUS"]
    L += ["%d 0 %.15g" % (i + 1, r[i]) for i in range(n)]
    L += ["End NodalData", "", "Begin NodalData COHESIVE_GROUP"]
    L += ["%d 0 1" % (i + 1) for i in range(n)]
    L += ["End NodalData", "", "Begin SubModelPart PartsCont_specimen", "  Begin SubModelPartData",
          "  End SubModelPartData", "  Begin SubModelPartNodes"]
    L += ["%d" % (i + 1) for i in range(n)]
    L += ["  End SubModelPartNodes", "  Begin SubModelPartElements"]
    L += ["%d" % (i + 1) for i in range(n)]
    L += ["  End SubModelPartElements", "  Begin SubModelPartConditions",
          "  End SubModelPartConditions", "End SubModelPart", ""]
    (case / f"{PROBLEM}DEM.mdpa").write_text("\n".join(L))

    # ---- plates -------------------------------------------------------------------------
    bot_nodes, bot_conds = _plate(zlo, half, plate_cells, 1, 1, 0)
    top_nodes, top_conds = _plate(zhi, half, plate_cells, 1 + len(bot_nodes), 1 + len(bot_conds), 0)
    W = ["Begin ModelPartData", "End ModelPartData", "", "Begin Properties 0", "End Properties", "",
         "Begin Nodes"]
    W += ["%d %.15g %.15g %.15g" % nd for nd in bot_nodes + top_nodes]
    W += ["End Nodes", "", "Begin Conditions RigidFace3D3N"]
    W += ["%d %d %d %d %d" % c for c in bot_conds + top_conds]
    W += ["End Conditions", ""]
    for name, nodes, conds, vz in (("BOTTOM", bot_nodes, bot_conds, +0.5 * velocity),
                                   ("TOP", top_nodes, top_conds, -0.5 * velocity)):
        W += [f"Begin SubModelPart DEM-FEM-Wall_{name}", "  Begin SubModelPartData",
              f"    LINEAR_VELOCITY [3] (0.0, 0.0, {vz!r})", "    VELOCITY_PERIOD 0.0",
              "    ANGULAR_VELOCITY [3] (0.0, 0.0, 0.0)", "    ROTATION_CENTER [3] (0.0, 0.0, 0.0)",
              "    ANGULAR_VELOCITY_PERIOD 0.0", "    VELOCITY_START_TIME 0.0",
              "    VELOCITY_STOP_TIME 1000.0", "    ANGULAR_VELOCITY_START_TIME 0.0",
              "    ANGULAR_VELOCITY_STOP_TIME 1000.0", "    FIXED_MESH_OPTION 0",
              "    RIGID_BODY_MOTION 1", "    FREE_BODY_MOTION 0", "    IS_GHOST 0",
              f"    IDENTIFIER {name}",
              "    FORCE_INTEGRATION_GROUP 0", "  End SubModelPartData",
              "  Begin SubModelPartNodes"]
        W += ["    %d" % nd[0] for nd in nodes]
        W += ["  End SubModelPartNodes", "  Begin SubModelPartConditions"]
        W += ["    %d" % c[0] for c in conds]
        W += ["  End SubModelPartConditions", "End SubModelPart", ""]
    (case / f"{PROBLEM}DEM_FEM_boundary.mdpa").write_text("\n".join(W))

    # ---- materials ----------------------------------------------------------------------
    strength = float(tensile_strength) * sigma_scale
    mats = {
        "materials": [
            {"material_name": "concrete", "material_id": 1,
             "Variables": {"PARTICLE_DENSITY": density, "YOUNG_MODULUS": young,
                           "POISSON_RATIO": poisson}},
            {"material_name": "plate", "material_id": 2,
             "Variables": {"YOUNG_MODULUS": young, "POISSON_RATIO": poisson,
                           "COMPUTE_WEAR": False}},
        ],
        "material_relations": [
            {"material_names_list": ["concrete", "concrete"], "material_ids_list": [1, 1],
             "Variables": {
                 "DEM_CONTINUUM_CONSTITUTIVE_LAW_NAME": "DEM_KDEM_Rankine",
                 "DEM_DISCONTINUUM_CONSTITUTIVE_LAW_NAME": "DEM_D_Linear_viscous_Coulomb",
                 "STATIC_FRICTION": friction, "DYNAMIC_FRICTION": friction,
                 "FRICTION_DECAY": 500.0, "COEFFICIENT_OF_RESTITUTION": restitution,
                 "PARTICLE_COHESION": 0.0, "PARTICLE_MATERIAL": 1,
                 "ROLLING_FRICTION": 0.0, "ROLLING_FRICTION_WITH_WALLS": 0.0,
                 "CONTACT_SIGMA_MIN": strength, "CONTACT_TAU_ZERO": strength,
                 "CONTACT_INTERNAL_FRICC": 0.0, "INTERNAL_COHESION": strength,
                 "INTERNAL_FRICTION_ANGLE": 0.0,
                 "ROTATIONAL_MOMENT_COEFFICIENT": rotational_moment_coefficient,
                 "KDEM_STANDARD_DEVIATION_TAU_ZERO": 0.0, "KDEM_STANDARD_DEVIATION_FRICTION": 0.0,
                 "SHEAR_ENERGY_COEF": 0.0, "LOOSE_MATERIAL_YOUNG_MODULUS": young,
                 "FRACTURE_ENERGY": 0.0, "IS_UNBREAKABLE": False,
                 "DEM_ROLLING_FRICTION_MODEL_NAME": "DEMRollingFrictionModelConstantTorque"}},
            {"material_names_list": ["concrete", "plate"], "material_ids_list": [1, 2],
             "Variables": {
                 "DEM_DISCONTINUUM_CONSTITUTIVE_LAW_NAME": "DEM_D_Linear_viscous_Coulomb",
                 "STATIC_FRICTION": wall_friction, "DYNAMIC_FRICTION": wall_friction,
                 "FRICTION_DECAY": 500.0, "COEFFICIENT_OF_RESTITUTION": restitution,
                 "ROLLING_FRICTION": 0.0, "ROLLING_FRICTION_WITH_WALLS": 0.0,
                 "WALL_COHESION": 0.0, "SEVERITY_OF_WEAR": 0.0, "IMPACT_WEAR_SEVERITY": 0.0,
                 "BRINELL_HARDNESS": 200.0,
                 "DEM_ROLLING_FRICTION_MODEL_NAME": "DEMRollingFrictionModelConstantTorque"}},
        ],
        "material_assignation_table": [["SpheresPart.PartsCont_specimen", "concrete"],
                                       ["RigidFacePart", "plate"]],
    }
    (case / "MaterialsDEM.json").write_text(json.dumps(mats, indent=2))

    # ---- project parameters -------------------------------------------------------------
    pp = {
        "Dimension": 3, "PeriodicDomainOption": False, "BoundingBoxOption": False,
        "AutomaticBoundingBoxOption": False, "dem_inlet_option": False,
        "GravityX": 0.0, "GravityY": 0.0, "GravityZ": 0.0, "RotationOption": True,
        "CleanIndentationsOption": False,
        "solver_settings": {"strategy": "continuum_sphere_strategy",
                            "RemoveBallsInitiallyTouchingWalls": False,
                            "model_import_settings": {"input_type": "mdpa",
                                                      "input_filename": PROBLEM + "DEM"},
                            "material_import_settings": {"materials_filename": "MaterialsDEM.json"}},
        "VirtualMassCoefficient": 1.0, "RollingFrictionOption": False, "GlobalDamping": 0.0,
        "ContactMeshOption": False, "OutputFileType": "Binary", "Multifile": "multiple_files",
        "ElementType": "SphericContPartDEMElement3D",
        "TranslationalIntegrationScheme": "Symplectic_Euler",
        "RotationalIntegrationScheme": "Direct_Integration",
        "AutomaticTimestep": False, "DeltaTimeSafetyFactor": 1.0,
        "MaxTimeStep": float(time_step), "FinalTime": float(final_time),
        "ControlTime": 1e9, "NeighbourSearchFrequency": 50,
        "DeltaOption": "Absolute", "SearchTolerance": float(search_tolerance),
        "search_tolerance_against_walls": 0.0, "AmplifiedSearchRadiusExtension": 0.0,
        "MaxAmplificationRatioOfSearchRadius": 10,
        "PoissonEffectOption": True, "ShearStrainParallelToBondOption": True,
        "ComputeStressTensorOption": True, "DontSearchUntilFailure": False,
        "do_print_results_option": False, "post_gid_option": False, "post_vtk_option": False,
        "GraphExportFreq": 1e9, "VelTrapGraphExportFreq": 1e9, "OutputTimeStep": 1e9,
        "PostVelocity": False, "PostDisplacement": False, "PostRadius": False,
        "output_configuration": {"print_number_of_neighbours_histogram": True},
        "problem_name": PROBLEM,
    }
    (case / "ProjectParametersDEM.json").write_text(json.dumps(pp, indent=2))
    return {"case_dir": str(case), "particles": n, "plate_z": [zlo, zhi], "length": zhi - zlo,
            "plate_half_width": half, "graph_every": graph_every}
