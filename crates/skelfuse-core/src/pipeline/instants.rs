//! Where the fusion over time puts what it makes at each output instant
//! beside the angles: the fused pose and every sensor's orientation. A long
//! session's poses and orientations are most of its memory, so they go to
//! an [`InstantSink`] block by block, in order: [`KeptInstants`] keeps them
//! whole (what [`super::fuse`] returns), a writer streams them to its files
//! as they come ([`super::fuse_into`]).

use nalgebra::UnitQuaternion;

use crate::eval::angles::AngleSeries;
use crate::skeleton::{KinectFrame, Pose};

/// A block of consecutive output instants, as the fusion made them.
#[derive(Debug, Clone, Copy)]
pub struct FusedInstants<'a> {
    /// Index of the block's first instant among all the output's.
    pub first: usize,
    /// The instants, session clock, s.
    pub time_s: &'a [f64],
    /// The fused pose at each instant.
    pub poses: &'a [Pose],
    /// Each sensor's orientation (sensor → camera; `None` in its gaps) at
    /// each instant, instant-major: `sensors.len()` per instant.
    pub orientations: &'a [Option<UnitQuaternion<f64>>],
    /// The sensors, in the order of each instant's orientations.
    pub sensors: &'a [String],
}

impl FusedInstants<'_> {
    /// The orientations at the block's `k`-th instant, in `sensors` order.
    pub fn orientations_at(&self, k: usize) -> &[Option<UnitQuaternion<f64>>] {
        let n = self.sensors.len();
        &self.orientations[k * n..(k + 1) * n]
    }
}

/// What the fusion over time is about to make, told to the sink first.
#[derive(Debug, Clone, Copy)]
pub struct FusionPlan<'a> {
    /// Every output instant, session clock, s.
    pub time_s: &'a [f64],
    /// The sensors, in the order of each instant's orientations.
    pub sensors: &'a [String],
    /// The camera's frames, their times on the session clock.
    pub kinect: &'a [KinectFrame],
}

/// Takes the fusion's instants block by block.
pub trait InstantSink {
    /// A block's own state, kept from wave to wave (its rows as text, say).
    type Block: Default + Send;
    /// Why the sink could not take a block; it stops the fusion.
    type Error: std::error::Error + Send + 'static;

    /// Once, before the first block.
    fn begin(&mut self, plan: &FusionPlan<'_>) -> Result<(), Self::Error> {
        let _ = plan;
        Ok(())
    }

    /// A block's work that may run on any thread, beside other blocks'.
    fn prepare(instants: &FusedInstants<'_>, block: &mut Self::Block) -> Result<(), Self::Error>;

    /// Each block in order, on the fusing thread, after its `prepare`.
    fn take(
        &mut self,
        instants: &FusedInstants<'_>,
        block: &mut Self::Block,
    ) -> Result<(), Self::Error>;
}

/// The sink that keeps every instant: the skeleton and the orientations'
/// columns `<NAME>_qw, _qx, _qy, _qz` (NaN in gaps).
#[derive(Debug, Clone, Default)]
pub struct KeptInstants {
    skeleton: Vec<Pose>,
    orientation_columns: Vec<(String, Vec<f64>)>,
}

impl KeptInstants {
    /// The skeleton and the orientations at `time_s`, the instants taken.
    pub fn into_parts(self, time_s: &[f64]) -> (Vec<Pose>, AngleSeries) {
        (
            self.skeleton,
            AngleSeries {
                time_s: time_s.to_vec(),
                columns: self.orientation_columns,
            },
        )
    }

    /// Keeps a block of instants.
    pub fn keep(&mut self, instants: &FusedInstants<'_>) {
        if self.orientation_columns.is_empty() {
            self.orientation_columns = orientation_column_names(instants.sensors)
                .map(|name| (name, Vec::new()))
                .collect();
        }
        self.skeleton.extend_from_slice(instants.poses);
        for k in 0..instants.time_s.len() {
            for (s, q) in instants.orientations_at(k).iter().enumerate() {
                for (part, value) in quaternion_parts(q).into_iter().enumerate() {
                    self.orientation_columns[4 * s + part].1.push(value);
                }
            }
        }
    }
}

impl InstantSink for KeptInstants {
    type Block = ();
    type Error = std::convert::Infallible;

    fn prepare(_: &FusedInstants<'_>, _: &mut ()) -> Result<(), Self::Error> {
        Ok(())
    }

    fn take(&mut self, instants: &FusedInstants<'_>, _: &mut ()) -> Result<(), Self::Error> {
        self.keep(instants);
        Ok(())
    }
}

/// orientations.csv's columns after `time_s`: `<NAME>_qw, _qx, _qy, _qz`
/// per sensor.
pub fn orientation_column_names(sensors: &[String]) -> impl Iterator<Item = String> + '_ {
    sensors
        .iter()
        .flat_map(|name| ["qw", "qx", "qy", "qz"].map(|part| format!("{name}_{part}")))
}

/// An orientation as its columns' values, w, x, y, z; NaN when unknown.
pub fn quaternion_parts(q: &Option<UnitQuaternion<f64>>) -> [f64; 4] {
    // nalgebra keeps (i, j, k, w); the columns are w, x, y, z.
    q.map_or([f64::NAN; 4], |q| [q.w, q.i, q.j, q.k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn kept_instants_lay_each_sensor_out_as_w_x_y_z_columns() {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
        let sensors = ["RA".to_string(), "T".to_string()];
        let orientations = [Some(q), None, None, Some(q)];
        let poses = [Pose::default(), Pose::default()];
        let mut kept = KeptInstants::default();
        kept.keep(&FusedInstants {
            first: 0,
            time_s: &[0.0, 0.01],
            poses: &poses,
            orientations: &orientations,
            sensors: &sensors,
        });
        let (skeleton, columns) = kept.into_parts(&[0.0, 0.01]);
        assert_eq!(skeleton.len(), 2);
        let names: Vec<&str> = columns.columns.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            ["RA_qw", "RA_qx", "RA_qy", "RA_qz", "T_qw", "T_qx", "T_qy", "T_qz"]
        );
        assert_eq!(columns.column("RA_qw").unwrap()[0], (0.25f64).cos());
        assert_eq!(columns.column("RA_qz").unwrap()[0], (0.25f64).sin());
        assert!(columns.column("RA_qx").unwrap()[1].is_nan());
        assert_eq!(columns.column("T_qw").unwrap()[1], (0.25f64).cos());
    }
}
