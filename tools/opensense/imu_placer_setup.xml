<?xml version="1.0" encoding="UTF-8" ?>
<!-- OpenSense IMU placer for skelfuse's fused_orientations.sto (`skelfuse
     fuse --opensim`): the orientations are already in OpenSim's frame (y up,
     the lab frame of the export), so no rotation is applied; there is no
     pelvis sensor, so the torso sensor sets the model's heading: its z axis
     points to the subject's back, so forward is -z. The calibration file must
     hold the stand (the model's default pose is an upright stand);
     tools/opensense/run_opensense.py cuts it from fused_orientations.sto with
     report.json's stand_s. Paths are relative to where the tool runs. -->
<OpenSimDocument Version="40600">
	<IMUPlacer>
		<model_file>Rajagopal2015_opensense.osim</model_file>
		<orientation_file_for_calibration>stand_orientations.sto</orientation_file_for_calibration>
		<sensor_to_opensim_rotations>0 0 0</sensor_to_opensim_rotations>
		<base_imu_label>torso_imu</base_imu_label>
		<base_heading_axis>-z</base_heading_axis>
		<output_model_file>calibrated_Rajagopal2015_opensense.osim</output_model_file>
	</IMUPlacer>
</OpenSimDocument>
