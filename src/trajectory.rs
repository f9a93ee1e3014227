//! Ground-truth trajectory CSV, one row per physics step. Floats are printed with Rust's
//! shortest round-trip formatting, so reading a file back gives the same bits, and two runs
//! that computed the same trajectory produce byte-identical files.

use rtflight_laws::stages::GroundTruth;
use std::fmt::Write as _;

/// The header row.
pub const HEADER: &str = "time_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,qw,qx,qy,qz,p_radps,q_radps,r_radps,motor0,motor1,motor2,motor3,motor4,motor5,motor6,motor7";

/// Appends the CSV row of step `step` (period `step_ns`) to `out`.
pub fn write_row(out: &mut String, step: u64, step_ns: u64, t: &GroundTruth) {
    // Division is correctly rounded: whole seconds print as whole numbers.
    let time = (step * step_ns) as f64 / 1e9;
    let _ = write!(
        out,
        "{time},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        t.position.x,
        t.position.y,
        t.position.z,
        t.velocity.x,
        t.velocity.y,
        t.velocity.z,
        t.attitude.w,
        t.attitude.i,
        t.attitude.j,
        t.attitude.k,
        t.angular_velocity.x,
        t.angular_velocity.y,
        t.angular_velocity.z
    );
    for m in &t.motor_command[..8] {
        let _ = write!(out, ",{m}");
    }
    out.push('\n');
}
