<?xml version="1.0" encoding="UTF-8" ?>
<!-- OpenSense IMU inverse kinematics on skelfuse's fused_orientations.sto
     with the model the placer calibrated (imu_placer_setup.xml). No rotation:
     the orientations are in OpenSim's frame already. Set time_range to the
     motion (report.json's motion_s). -->
<OpenSimDocument Version="40600">
	<IMUInverseKinematicsTool>
		<model_file>calibrated_Rajagopal2015_opensense.osim</model_file>
		<orientations_file>fused_orientations.sto</orientations_file>
		<sensor_to_opensim_rotations>0 0 0</sensor_to_opensim_rotations>
		<time_range>0 1e9</time_range>
		<results_directory>.</results_directory>
		<output_motion_file>opensense_ik.mot</output_motion_file>
	</IMUInverseKinematicsTool>
</OpenSimDocument>
