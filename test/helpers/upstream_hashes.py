"""
RIHS01 hashes of the simulation_interfaces types the node serves, as upstream's sources give them.

Computed from ros-simulation/simulation_interfaces at its kilted branch (1.6.1,
commit c6459b7546ab9067ba1b034ffee142ecf0b97b73): its nine .msg/.srv/.action
files for these types, built by rosidl's own rosidl_generator_type_description
4.9.5 and read from the JSON files it writes (test/house/test_interfaces.py
holds the built package to them, test/ros/test_simulation_services.py what the
running node advertises).
"""

#: RIHS01 of every type of the subset, from upstream's sources (see the module docstring).
UPSTREAM_HASHES = {
    'simulation_interfaces/action/SimulateSteps':
        'RIHS01_f0837c898e1219cd73bf4c041feab41e8c533e8e1057e982744dba7b093467eb',
    'simulation_interfaces/action/SimulateSteps_Feedback':
        'RIHS01_735661ca01115eb9bca068c3f2cb79bd790cd46962317ce7ee9081a5915c9a77',
    'simulation_interfaces/action/SimulateSteps_FeedbackMessage':
        'RIHS01_a30dee7ee7380769e616406ec5067b238aa2b27e1dbd7a5957fba1d908d7754d',
    'simulation_interfaces/action/SimulateSteps_GetResult':
        'RIHS01_a1dae0516ab5c70d6d797e1bcd55c9448dfbb1966643f1ebd3e3f153d8169ae0',
    'simulation_interfaces/action/SimulateSteps_GetResult_Event':
        'RIHS01_d54ebdeb0c9bb6a086c9ab85d4e924b65f605e0f3a9ddc554d8d7a09f287e78f',
    'simulation_interfaces/action/SimulateSteps_GetResult_Request':
        'RIHS01_4591b0bfbcb881003bbd46a2acebcaddceb977e5352905218688ce5ed051fdeb',
    'simulation_interfaces/action/SimulateSteps_GetResult_Response':
        'RIHS01_5658172e771cb145a986a8ef4c2b80b5407b741038453b8539e35bed5ff23207',
    'simulation_interfaces/action/SimulateSteps_Goal':
        'RIHS01_3f02c5df1dcdc7c08efee7f47c953c42c11686e0df8f8bbfb2d7e901f0d440d2',
    'simulation_interfaces/action/SimulateSteps_Result':
        'RIHS01_a1384eaee4ca7ae9238e612dfe26939dd0922cae664be1b5886cf773718823dc',
    'simulation_interfaces/action/SimulateSteps_SendGoal':
        'RIHS01_504407b9ff5617a737df8222cf581452b4f2e699e11e940d8d36590c5fb07d01',
    'simulation_interfaces/action/SimulateSteps_SendGoal_Event':
        'RIHS01_ca2cc24c32b764bb97aed990587f410e89546bb64af5805ece2673d19c914d7b',
    'simulation_interfaces/action/SimulateSteps_SendGoal_Request':
        'RIHS01_275e6fd2fafc5d33dcdc83bdea6de5cf29f30b9df74a3b9514a8c5d501fd0fe3',
    'simulation_interfaces/action/SimulateSteps_SendGoal_Response':
        'RIHS01_755f44a68d1e8d116f50dfed7ab30a140137fb71ad59eca4851d55abe2b3d4c2',
    'simulation_interfaces/msg/Result':
        'RIHS01_cf43a306adff3337a0a47143d8f5689933bc70a30478f13b077dc1fe3bc5ad17',
    'simulation_interfaces/msg/SimulationState':
        'RIHS01_bb9f87ccdd98fba113052a512d9801e84ce732d0a2b3c2b0cb281828de36e415',
    'simulation_interfaces/msg/SimulatorFeatures':
        'RIHS01_8b101c8529bc0ea3dcf056078254768f39832b9ef0adaf93bd5cea96c0de3305',
    'simulation_interfaces/srv/GetSimulationState':
        'RIHS01_3362dcebee4b1afebbf9c4beee5c79c1455385aded62092a892d61fde8644f30',
    'simulation_interfaces/srv/GetSimulationState_Event':
        'RIHS01_34cdb4f06989af235d3403650bae196550a928870b69740899fadc922899748f',
    'simulation_interfaces/srv/GetSimulationState_Request':
        'RIHS01_c6d65bc5c0a95ca2886bc57f146f803e01722c84ddb5acd5f32a4417f55eecfb',
    'simulation_interfaces/srv/GetSimulationState_Response':
        'RIHS01_dc80ce852a5ab04c2b23cdd47910cee1bcc46e0f1931cac85825e6916b15517f',
    'simulation_interfaces/srv/GetSimulatorFeatures':
        'RIHS01_abb9439c8cf196722a469fb6c68b44b484f198c2a1356ac38849a29c2a20a794',
    'simulation_interfaces/srv/GetSimulatorFeatures_Event':
        'RIHS01_2716384dc5445ebe9e7eda1021e5739b8c62ab985dccc3c506ba840c67e810b8',
    'simulation_interfaces/srv/GetSimulatorFeatures_Request':
        'RIHS01_982b8c1adef1d556f6ecdc019d1269fc39413626a9222d73b4fc874bd798b7db',
    'simulation_interfaces/srv/GetSimulatorFeatures_Response':
        'RIHS01_ede4dc8227cbb2f86a24612c999dcaa67d17dab21dab566cefdc233e7a2a65d1',
    'simulation_interfaces/srv/ResetSimulation':
        'RIHS01_4ce285d7ff9b8ac70dcc95161f32bf54c05a6f4b13427990e41ab40c36c39646',
    'simulation_interfaces/srv/ResetSimulation_Event':
        'RIHS01_dd7cbcb886e466ab23216c7033f25e8534e5255a73877944338bb301e7b29626',
    'simulation_interfaces/srv/ResetSimulation_Request':
        'RIHS01_2c766d09c3aa30f01fadc55a42fd760b63db358c7d1d3b6a64ea9978225ffbc7',
    'simulation_interfaces/srv/ResetSimulation_Response':
        'RIHS01_718428121e0f1755720878d3c28f1688da7581ee5a5d56d26d10d941a28a50a0',
    'simulation_interfaces/srv/SetSimulationState':
        'RIHS01_a868b916dce49974f637ba252141258c4b07b0c06858b88af560e3eb6bfbcb30',
    'simulation_interfaces/srv/SetSimulationState_Event':
        'RIHS01_aea08cbc96bd8c6c88ba9ab79f98a73bf3028c35ea8e1f47bf5fc9d82cbc6b9a',
    'simulation_interfaces/srv/SetSimulationState_Request':
        'RIHS01_73283477d36ba619db2ac37a3e599077ca244502c9d8ca2a7183afcb2224f476',
    'simulation_interfaces/srv/SetSimulationState_Response':
        'RIHS01_6351aebf2bbf06e2993977918b944240f7403b532a9e4a344c53e71a56afd174',
    'simulation_interfaces/srv/StepSimulation':
        'RIHS01_913fe0653690ce6bf8f09f316e6a626747012e9fca31e26719910d417aa8565c',
    'simulation_interfaces/srv/StepSimulation_Event':
        'RIHS01_1796fda54ba381a56d32c10784cabf78e14d6c8a1912a515a47d6597ad431d90',
    'simulation_interfaces/srv/StepSimulation_Request':
        'RIHS01_cda33f6887815f3dce0f90e61fd8efd39bda13ae264ddede15c33fbad890630e',
    'simulation_interfaces/srv/StepSimulation_Response':
        'RIHS01_5b4acf2d0ce7c3fc125d0bef2acb9b5a81377e80db6b696b81beeffb9824fb5c',
}
