<?xml version="1.0" encoding="UTF-8"?>
<!-- adaptive_pendulum (#12, #22): one enclave per node; generated from wire/topics.py by security.py -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/adaptive_pendulum/trajectory_generator">
      <profiles>
        <profile ns="/" node="trajectory_generator">
          <topics publish="ALLOW">
            <topic>desired</topic>
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
            <topic>diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/pd_controller">
      <profiles>
        <profile ns="/" node="pd_controller">
          <topics publish="ALLOW">
            <topic>pd/effort</topic>
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>desired</topic>
            <topic>joint_states</topic>
            <topic>diagnostics</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/feedforward_controller">
      <profiles>
        <profile ns="/" node="feedforward_controller">
          <topics publish="ALLOW">
            <topic>feedforward/effort</topic>
            <topic>feedforward/estimates</topic>
            <topic>feedforward/excitation</topic>
            <topic>feedforward/lyapunov</topic>
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>desired</topic>
            <topic>joint_states</topic>
            <topic>joint_accelerations</topic>
            <topic>diagnostics</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/pendulum_plant">
      <profiles>
        <profile ns="/" node="pendulum_plant">
          <topics publish="ALLOW">
            <topic>joint_states</topic>
            <topic>joint_accelerations</topic>
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>pd/effort</topic>
            <topic>feedforward/effort</topic>
            <topic>diagnostics</topic>
            <topic>recorder/progress</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/mcap_recorder">
      <profiles>
        <profile ns="/" node="mcap_recorder">
          <topics publish="ALLOW">
            <topic>recorder/progress</topic>
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>desired</topic>
            <topic>joint_states</topic>
            <topic>joint_accelerations</topic>
            <topic>pd/effort</topic>
            <topic>feedforward/effort</topic>
            <topic>feedforward/estimates</topic>
            <topic>feedforward/excitation</topic>
            <topic>feedforward/lyapunov</topic>
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
          <services request="ALLOW">
            <service>trajectory_generator/list_parameters</service>
            <service>trajectory_generator/get_parameters</service>
            <service>pd_controller/list_parameters</service>
            <service>pd_controller/get_parameters</service>
            <service>feedforward_controller/list_parameters</service>
            <service>feedforward_controller/get_parameters</service>
            <service>pendulum_plant/list_parameters</service>
            <service>pendulum_plant/get_parameters</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/live_view">
      <profiles>
        <profile ns="/" node="live_view">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>desired</topic>
            <topic>joint_states</topic>
            <topic>joint_accelerations</topic>
            <topic>pd/effort</topic>
            <topic>feedforward/effort</topic>
            <topic>feedforward/estimates</topic>
            <topic>feedforward/excitation</topic>
            <topic>feedforward/lyapunov</topic>
            <topic>clock</topic>
            <topic>diagnostics</topic>
            <topic>recorder/progress</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
          <services request="ALLOW">
            <service>pd_controller/describe_parameters</service>
            <service>pd_controller/get_parameter_types</service>
            <service>pd_controller/get_parameters</service>
            <service>pd_controller/list_parameters</service>
            <service>pd_controller/set_parameters</service>
            <service>pd_controller/set_parameters_atomically</service>
            <service>feedforward_controller/describe_parameters</service>
            <service>feedforward_controller/get_parameter_types</service>
            <service>feedforward_controller/get_parameters</service>
            <service>feedforward_controller/list_parameters</service>
            <service>feedforward_controller/set_parameters</service>
            <service>feedforward_controller/set_parameters_atomically</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>pendulum_plant/describe_parameters</service>
            <service>pendulum_plant/get_parameter_types</service>
            <service>pendulum_plant/get_parameters</service>
            <service>pendulum_plant/list_parameters</service>
            <service>pendulum_plant/set_parameters</service>
            <service>pendulum_plant/set_parameters_atomically</service>
          </services>
        </profile>
        <profile ns="/" node="live_view_taps">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/run_bringup">
      <profiles>
        <profile ns="/" node="run_bringup">
          <topics publish="ALLOW">
            <topic>diagnostics</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>diagnostics</topic>
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
          <services request="ALLOW">
            <service>trajectory_generator/change_state</service>
            <service>trajectory_generator/get_state</service>
            <service>trajectory_generator/set_parameters</service>
            <service>pd_controller/change_state</service>
            <service>pd_controller/get_state</service>
            <service>pd_controller/set_parameters</service>
            <service>feedforward_controller/change_state</service>
            <service>feedforward_controller/get_state</service>
            <service>feedforward_controller/set_parameters</service>
            <service>pendulum_plant/change_state</service>
            <service>pendulum_plant/get_state</service>
            <service>pendulum_plant/set_parameters</service>
            <service>mcap_recorder/change_state</service>
            <service>mcap_recorder/get_state</service>
            <service>mcap_recorder/set_parameters</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/adaptive_pendulum/security_probe">
      <profiles>
        <profile ns="/" node="security_probe">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
