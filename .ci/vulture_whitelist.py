"""Names vulture (CI, `[tool.vulture]` in pyproject.toml) reports as unused that are used in a
way it cannot see.  Each group says why.  Dead code is deleted, not listed here; the last two
groups are in modules others own (the plant; the CAN bus and controller, being merged on
another branch), whose owners delete or keep these names and then drop the lines."""

# ruff: noqa: B018, E702, F821
# fmt: off

# -- registries: found by name, never referenced directly --------------------------------
ClearPause; FaultReset; Hold; Spindle; SetPauseThreshold; Wait; PowerEnable  # pendant commands
ClearPauseVerb; FaultResetVerb; HoldVerb; MoveJointVerb; MoveLinearVerb; ServoOffVerb  # @register
ServoOnVerb; SetPauseThresholdVerb; SpindleVerb; WaitVerb; make_verb
MoveScenario; MillScenario  # harness.scenarios registry
ContactHoldScenario  # harness.scenarios registry
_none; _halfnormal; _uniform; _normal; _pareto  # emulator.timing LATENCY_MODELS (@latency_model)

# -- protocols of third parties: called by python-can, SimPy, pytest or through getattr -----
_.on_queue; _.on_wire  # bus hooks, dispatched by CanBus.add_hook through getattr
_.bitrate_switch; _.error_state_indicator  # can.Message slots a SimMessage fills
_._ok  # simpy.Event's attribute, set by emulator.sched for SimPy
pytestmark; pytest_collection_modifyitems  # pytest (module marks; conftest hook)

# -- documented tables: a complete table is kept whole -------------------------------------
CAN_ERR_CRTL_RX_OVERFLOW; CAN_ERR_CRTL_TX_OVERFLOW; CAN_ERR_CRTL_UNSPEC  # linux/can/error.h
CAN_ERR_LOSTARB; CAN_ERR_PROT_OVERLOAD; CAN_ERR_TRX; CAN_ERR_TX_TIMEOUT
FORCE_BLOCK_LEN  # docs/dpm.md
PHASES  # firmware.trajectory's profile phases, named in docs/firmware.md

# -- diagnostics: counters of the hardware and firmware models, read by users and tests ----
_.overruns; _.tx_dropped; _.accesses; _.stale_count; _.sync_count

# -- plant/ (its owners decide) ----------------------------------------------------------
THETA2; _.engagement; _.joint; _.max_output_torque; _.signed_distance
motor_angle_rad; pin_sockets_m; rig_force_n; tip_x_m; tip_y_m; tip_z_m  # Truth fields
f_cut  # tests/test_plant_bone.py
DAC_FULL_SCALE  # emulator/boards/hwconfig.py

# -- emulator/can (bus and controller being merged on the CAN branch) ----------------------
_.bits_to_ns; _.remove_hook; _.rx_errors; _.rx_ok; _.tx_errors; _.warning
count_stuff_bits; stuffed_frame_ns

# -- read by mypy only -----------------------------------------------------------------------
safety  # .ci/hal_conformance.py

# -- CANopen (firmware/sdo.py, harness/canplugin.py, harness/live.py) -------------------------
ABORT_UNSUPPORTED; ABORT_GENERAL  # CiA 301 SDO abort codes, a documented table
_.requests; _.aborts; _.rejected  # diagnostics counters
_.channel_info; _._recv_internal  # python-can BusABC protocol
achieved_factor; lateness_p50_us; lateness_p99_us; lateness_max_us  # report fields (JSON)
_.RESPONSE_TIMEOUT  # canopen's SdoClient setting, set by a test
lever0_m; lever1_m; lever_tool_m  # plant.free_space.FreeCube fields, read by tuple unpacking
viscous; stop_damping  # plant.plant.JointConst fields, flattened into joint_step's constants row
lateral_n; registration  # firmware.memory records: what the verbs report and keep for later verbs
MODULES  # firmware.verbtable: importing the verb modules registers them; the tuple names them
repaired_bytes  # campaign run report field (printed, JSON)
