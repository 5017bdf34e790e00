//! Trajectory files: TUM (what `evo` reads) and CSV.

use std::fmt::Write as _;

use crate::ekf::filter::index::*;
use crate::ekf::node::FilteredState;

/// TUM trajectory format: `stamp x y z qx qy qz qw`, one pose per line.
pub fn tum(trajectory: &[FilteredState]) -> String {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for s in trajectory {
        let q = s.orientation();
        let _ = writeln!(
            out,
            "{:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
            s.stamp_secs, s.state[X], s.state[Y], s.state[Z], q.i, q.j, q.k, q.w
        );
    }
    out
}

/// The ground-truth poses in the same TUM form, so `evo_ape tum TRUTH.tum
/// ESTIMATE.tum` compares them (see [`crate::evaluation::NearestStampApe`]).
pub fn ground_truth_tum(truth: &[crate::evaluation::PoseSample]) -> String {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw\n");
    for s in truth {
        let q = nalgebra::UnitQuaternion::from_euler_angles(s.rpy[0], s.rpy[1], s.rpy[2]);
        let [x, y, z] = s.position;
        let _ = writeln!(out, "{:.9} {x:.9} {y:.9} {z:.9} {:.9} {:.9} {:.9} {:.9}", s.stamp_secs, q.i, q.j, q.k, q.w);
    }
    out
}

/// Column names of [`csv`].
pub const CSV_HEADER: &str = "stamp_secs,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vx_mps,vy_mps,vz_mps,vroll_radps,vpitch_radps,vyaw_radps,ax_mps2,ay_mps2,az_mps2,x_std_m,y_std_m,z_std_m,yaw_std_rad";

/// The full state per line, with the standard deviations of x, y, z and yaw.
pub fn csv(trajectory: &[FilteredState]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for s in trajectory {
        let _ = write!(out, "{:.9}", s.stamp_secs);
        for v in s.state.iter() {
            let _ = write!(out, ",{v:.9}");
        }
        for i in [X, Y, Z, YAW] {
            let _ = write!(out, ",{:.9}", s.covariance[(i, i)].max(0.0).sqrt());
        }
        out.push('\n');
    }
    out
}
