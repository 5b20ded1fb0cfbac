//! MCAP recordings of a run (`thaus run --mcap FILE`) or of a live session (`thaus serve
//! --record FILE`), for Foxglove and the ROS 2 tools that read MCAP.
//!
//! Every channel is JSON-encoded, its schema a JSON Schema (`jsonschema`) under the name
//! of the Foxglove message it is (`foxglove.PoseInFrame`, `foxglove.PosesInFrame`,
//! `foxglove.SceneUpdate`) or, for the two plottable series that Foxglove has no message
//! for, a `thaus.*` name. One message per controller step and channel, logged (and
//! published) at the step's time t, in nanoseconds; the `timestamp` field says the same.
//!
//! | topic | schema | what | when |
//! |---|---|---|---|
//! | `/truth/robot` | `foxglove.PoseInFrame` | the robot's true pose | `thaus run`, every step |
//! | `/truth/divers` | `foxglove.SceneUpdate` | a sphere per diver at its true position | `thaus run`, every step |
//! | `/measurement/robot` | `foxglove.PoseInFrame` | the pose measurement the controller received | steps with one |
//! | `/belief/robot` | `foxglove.SceneUpdate` | an arrow at the belief's mean pose and its 95 % position ellipse | steps with a belief |
//! | `/belief/divers` | `foxglove.SceneUpdate` | per diver with a belief: a sphere at its mean and its 95 % ellipse | steps with a belief |
//! | `/planner/path` | `foxglove.PosesInFrame` | the planned means of the step | steps with a plan |
//! | `/control/command` | `thaus.Command` | the command (X, Y, N) as `controls.csv` has it | every step |
//! | `/planner/status` | `thaus.PlannerStatus` | the status, its code, the fallback, the solve time | every step |
//!
//! The geometry is drawn in ENU (frame `world`: x east, y north, z up, yaw anticlockwise
//! from east; REP 103), so that it shows the right way up in Foxglove's 3D panel; THAUS's
//! NED is converted by `thaus_core::frame`. The scalar series keep THAUS's own frames and
//! units, as the CSV files do: the command in the body's FRD axes (N, N, N·m). The 95 %
//! ellipse of a 2-D Gaussian N(μ, Σ) is {p : (p − μ)ᵀ Σ⁻¹ (p − μ) = −2 ln 0.05}, drawn as a
//! loop of [`ELLIPSE_POINTS`] points.
//!
//! The `mcap` crate writes the file (chunked, uncompressed: its compressors are left out
//! of the build); a recording is made in a temporary file beside its destination and
//! renamed onto it when it is finished, so a failed run leaves none behind.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::{Matrix2, Vector2, Vector3, Vector6};
use serde_json::{Value, json};
use thaus::core::{Gaussian, frame};

/// Points of an ellipse's loop.
pub const ELLIPSE_POINTS: usize = 48;

/// The squared Mahalanobis radius of the 95 % ellipse of a 2-D Gaussian, −2 ln 0.05.
pub fn ellipse_k2() -> f64 {
    -2.0 * 0.05f64.ln()
}

/// The statuses of `/planner/status`, in the order of their `code`
/// (`thaus_sim::step_status_name`'s names).
pub const STATUSES: [&str; 7] = [
    "converged",
    "budget_exceeded",
    "infeasible",
    "failed",
    "nominal",
    "no_estimate",
    "fallback",
];

/// The channels: topic, schema name.
pub const CHANNELS: [(&str, &str); 8] = [
    ("/truth/robot", "foxglove.PoseInFrame"),
    ("/truth/divers", "foxglove.SceneUpdate"),
    ("/measurement/robot", "foxglove.PoseInFrame"),
    ("/belief/robot", "foxglove.SceneUpdate"),
    ("/belief/divers", "foxglove.SceneUpdate"),
    ("/planner/path", "foxglove.PosesInFrame"),
    ("/control/command", "thaus.Command"),
    ("/planner/status", "thaus.PlannerStatus"),
];

/// What one controller step gives a recording.
pub struct Frame<'a> {
    pub step: u64,
    /// Time (s), ≥ 0.
    pub t: f64,
    /// The true robot state and diver positions (a simulation only).
    pub truth: Option<(&'a Vector6<f64>, Vec<Vector2<f64>>)>,
    /// The pose measurement received, if any.
    pub pose: Option<Vector3<f64>>,
    pub robot: Option<&'a Gaussian<6>>,
    pub divers: &'a [Option<Gaussian<4>>],
    /// The planned means of the step, if it planned.
    pub plan: Option<Vec<Vector6<f64>>>,
    /// The command (body FRD).
    pub tau: Vector3<f64>,
    pub status: &'a str,
    pub fallback: Option<&'a str>,
    /// The controller's time (µs), if it reports one.
    pub solve_time_us: Option<f64>,
}

/// An MCAP file being written: to a temporary file beside `dest`, renamed onto it by
/// [`Recorder::finish`]; dropped unfinished, it removes the temporary file.
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: [u16; CHANNELS.len()],
    sequence: u32,
    temp: PathBuf,
    dest: PathBuf,
}

/// The temporary name of a recording of `dest`: `.NAME.thaus-partial` beside it.
fn temp_path(dest: &Path) -> Result<PathBuf> {
    let name = dest
        .file_name()
        .with_context(|| format!("{}: not a file name", dest.display()))?;
    let mut t = std::ffi::OsString::from(".");
    t.push(name);
    t.push(".thaus-partial");
    Ok(dest.with_file_name(t))
}

/// Checks `dest` before any work: `flag` names the option. It must not be a directory,
/// its directory must exist, and an existing file is replaced only with `force`.
pub fn check_destination(flag: &str, dest: &Path, force: bool) -> Result<()> {
    if dest.is_dir() {
        bail!("{flag} {}: is a directory, not a file", dest.display());
    }
    if dest.exists() && !force {
        bail!(
            "{flag} {}: exists (pass --force to replace it)",
            dest.display()
        );
    }
    let dir = match dest.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!("{flag} {}: its directory does not exist", dest.display());
    }
    Ok(())
}

impl Recorder {
    /// Starts a recording of `dest`, with the truth channels if `truth`.
    ///
    /// # Errors
    /// A destination without a file name, or a temporary file that cannot be made.
    pub fn create(dest: &Path, truth: bool) -> Result<Recorder> {
        let temp = temp_path(dest)?;
        let file = File::create(&temp).with_context(|| format!("creating {}", temp.display()))?;
        let mut rec = Recorder {
            writer: None,
            channels: [0; CHANNELS.len()],
            sequence: 0,
            temp,
            dest: dest.to_path_buf(),
        };
        let options = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("thaus ", env!("CARGO_PKG_VERSION")));
        let mut w = options.create(BufWriter::new(file))?;
        let no_metadata = BTreeMap::new();
        for (i, (topic, schema)) in CHANNELS.iter().enumerate() {
            if !truth && topic.starts_with("/truth/") {
                continue;
            }
            let data = serde_json::to_vec(&schema_json(schema))?;
            let id = w.add_schema(schema, "jsonschema", &data)?;
            rec.channels[i] = w.add_channel(id, topic, "json", &no_metadata)?;
        }
        rec.writer = Some(w);
        Ok(rec)
    }

    fn write(&mut self, channel: usize, log_time: u64, msg: &Value) -> Result<()> {
        let w = self.writer.as_mut().context("the recording is finished")?;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        w.write_to_known_channel(&header, &serde_json::to_vec(msg)?)?;
        Ok(())
    }

    /// Records one step.
    ///
    /// # Errors
    /// A time that is negative or not finite (an MCAP time is unsigned nanoseconds), or
    /// a failed write.
    pub fn record(&mut self, f: &Frame<'_>) -> Result<()> {
        let ns = nanoseconds(f.t)?;
        let stamp = json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 });
        if let Some((robot, divers)) = &f.truth {
            let pose = pose_in_frame(&stamp, &Vector3::new(robot[0], robot[1], robot[2]));
            self.write(0, ns, &pose)?;
            let entities: Vec<Value> = divers
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    entity(
                        &stamp,
                        &format!("diver{i}"),
                        vec![sphere(p)],
                        vec![],
                        vec![],
                    )
                })
                .collect();
            self.write(1, ns, &json!({ "deletions": [], "entities": entities }))?;
        }
        if let Some(p) = &f.pose {
            self.write(2, ns, &pose_in_frame(&stamp, p))?;
        }
        if let Some(b) = f.robot {
            let mean = Vector3::new(b.mean[0], b.mean[1], b.mean[2]);
            let cov = b.cov.fixed_view::<2, 2>(0, 0).into_owned();
            let e = entity(
                &stamp,
                "robot",
                vec![],
                vec![arrow(&mean)],
                vec![ellipse(&Vector2::new(mean[0], mean[1]), &cov)],
            );
            self.write(3, ns, &json!({ "deletions": [], "entities": [e] }))?;
        }
        if f.divers.iter().any(Option::is_some) {
            let entities: Vec<Value> = f
                .divers
                .iter()
                .enumerate()
                .filter_map(|(i, b)| {
                    let b = b.as_ref()?;
                    let mean = Vector2::new(b.mean[0], b.mean[1]);
                    let cov = b.cov.fixed_view::<2, 2>(0, 0).into_owned();
                    Some(entity(
                        &stamp,
                        &format!("diver{i}"),
                        vec![sphere(&mean)],
                        vec![],
                        vec![ellipse(&mean, &cov)],
                    ))
                })
                .collect();
            self.write(4, ns, &json!({ "deletions": [], "entities": entities }))?;
        }
        if let Some(plan) = &f.plan {
            let poses: Vec<Value> = plan
                .iter()
                .map(|x| pose(&Vector3::new(x[0], x[1], x[2])))
                .collect();
            let msg = json!({ "timestamp": stamp, "frame_id": "world", "poses": poses });
            self.write(5, ns, &msg)?;
        }
        let command = json!({
            "timestamp": stamp, "step": f.step,
            "X": f.tau[0], "Y": f.tau[1], "N": f.tau[2],
        });
        self.write(6, ns, &command)?;
        let code = STATUSES.iter().position(|s| *s == f.status);
        let status = json!({
            "timestamp": stamp, "step": f.step, "status": f.status,
            "code": code, "fallback": f.fallback, "solve_time_us": f.solve_time_us,
        });
        self.write(7, ns, &status)
    }

    /// Writes the summary and the footer, and renames the file onto its destination.
    pub fn finish(mut self) -> Result<()> {
        let mut w = self.writer.take().context("the recording is finished")?;
        w.finish()?;
        let mut file = w.into_inner();
        file.flush()?;
        file.get_mut().sync_all()?;
        drop(file);
        std::fs::rename(&self.temp, &self.dest).with_context(|| {
            format!(
                "renaming {} to {}",
                self.temp.display(),
                self.dest.display()
            )
        })?;
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            // Unfinished (an error): nothing is left behind.
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// `t` (s) in nanoseconds.
///
/// # Errors
/// A time that is negative, not finite, or past 2⁶⁴ ns.
pub fn nanoseconds(t: f64) -> Result<u64> {
    let ns = (t * 1e9).round();
    // u64::MAX as f64 rounds up to 2^64, which is out of range.
    if !(0.0..18_446_744_073_709_551_615.0).contains(&ns) {
        bail!(
            "t = {}: a recording needs a time ≥ 0 s (MCAP times are unsigned nanoseconds)",
            crate::compact(t)
        );
    }
    Ok(ns as u64)
}

/// A NED pose (x, y, ψ) as a Foxglove pose in ENU.
fn pose(p: &Vector3<f64>) -> Value {
    let e = frame::pose(p);
    let h = 0.5 * e[2];
    json!({
        "position": { "x": e[0], "y": e[1], "z": 0.0 },
        "orientation": { "x": 0.0, "y": 0.0, "z": h.sin(), "w": h.cos() },
    })
}

fn pose_in_frame(stamp: &Value, p: &Vector3<f64>) -> Value {
    json!({ "timestamp": stamp, "frame_id": "world", "pose": pose(p) })
}

fn color(r: f64, g: f64, b: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": 1.0 })
}

/// A sphere of 0.2 m at a NED position.
fn sphere(p: &Vector2<f64>) -> Value {
    json!({
        "pose": pose(&Vector3::new(p[0], p[1], 0.0)),
        "size": { "x": 0.2, "y": 0.2, "z": 0.2 },
        "color": color(0.9, 0.5, 0.1),
    })
}

/// An arrow along a NED pose's heading.
fn arrow(p: &Vector3<f64>) -> Value {
    json!({
        "pose": pose(p),
        "shaft_length": 0.3, "shaft_diameter": 0.04,
        "head_length": 0.12, "head_diameter": 0.1,
        "color": color(0.1, 0.4, 0.9),
    })
}

/// The points (ENU) of the 95 % ellipse of N(mean, cov) (NED): mean + k L (cos θ, sin θ)
/// with L Lᵀ = cov; none when cov is not positive definite.
pub fn ellipse_points(mean: &Vector2<f64>, cov: &Matrix2<f64>) -> Vec<Vector2<f64>> {
    let Some(l) = cov.cholesky().map(|c| c.l()) else {
        return Vec::new();
    };
    let k = ellipse_k2().sqrt();
    (0..ELLIPSE_POINTS)
        .map(|i| {
            let th = std::f64::consts::TAU * i as f64 / ELLIPSE_POINTS as f64;
            frame::position(&(mean + k * l * Vector2::new(th.cos(), th.sin())))
        })
        .collect()
}

/// A line loop of the 95 % ellipse.
fn ellipse(mean: &Vector2<f64>, cov: &Matrix2<f64>) -> Value {
    let points: Vec<Value> = ellipse_points(mean, cov)
        .iter()
        .map(|p| json!({ "x": p[0], "y": p[1], "z": 0.0 }))
        .collect();
    json!({
        "type": 1,
        "pose": pose(&Vector3::zeros()),
        "thickness": 0.02, "scale_invariant": false,
        "points": points, "color": color(0.1, 0.4, 0.9), "colors": [], "indices": [],
    })
}

/// A scene entity in frame `world`, replaced by the next one of its id.
fn entity(
    stamp: &Value,
    id: &str,
    spheres: Vec<Value>,
    arrows: Vec<Value>,
    lines: Vec<Value>,
) -> Value {
    json!({
        "timestamp": stamp, "frame_id": "world", "id": id,
        "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": false, "metadata": [],
        "arrows": arrows, "cubes": [], "spheres": spheres, "cylinders": [], "lines": lines,
        "triangles": [], "texts": [], "models": [],
    })
}

/// The JSON Schema of a channel's messages: the fields this module writes, under the
/// names of the Foxglove schemas (which have more, all optional or unused here).
fn schema_json(name: &str) -> Value {
    let num = json!({ "type": "number" });
    let obj = |props: Value| json!({ "type": "object", "properties": props });
    let time = obj(json!({
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 },
    }));
    let xyz = obj(json!({ "x": num, "y": num, "z": num }));
    let pose = obj(json!({
        "position": xyz,
        "orientation": obj(json!({ "x": num, "y": num, "z": num, "w": num })),
    }));
    let color = obj(json!({ "r": num, "g": num, "b": num, "a": num }));
    let array = |items: Value| json!({ "type": "array", "items": items });
    let string = json!({ "type": "string" });
    let body = match name {
        "foxglove.PoseInFrame" => obj(json!({
            "timestamp": time, "frame_id": string, "pose": pose,
        })),
        "foxglove.PosesInFrame" => obj(json!({
            "timestamp": time, "frame_id": string, "poses": array(pose.clone()),
        })),
        "foxglove.SceneUpdate" => {
            let sphere = obj(json!({ "pose": pose, "size": xyz, "color": color }));
            let arrow = obj(json!({
                "pose": pose, "shaft_length": num, "shaft_diameter": num,
                "head_length": num, "head_diameter": num, "color": color,
            }));
            let line = obj(json!({
                "type": { "type": "integer", "description": "0 strip, 1 loop, 2 list" },
                "pose": pose, "thickness": num, "scale_invariant": { "type": "boolean" },
                "points": array(xyz.clone()), "color": color, "colors": array(color.clone()),
                "indices": array(json!({ "type": "integer", "minimum": 0 })),
            }));
            let entity = obj(json!({
                "timestamp": time, "frame_id": string, "id": string, "lifetime": time,
                "frame_locked": { "type": "boolean" }, "metadata": array(json!({})),
                "arrows": array(arrow), "cubes": array(json!({})),
                "spheres": array(sphere), "cylinders": array(json!({})),
                "lines": array(line), "triangles": array(json!({})),
                "texts": array(json!({})), "models": array(json!({})),
            }));
            obj(json!({ "deletions": array(json!({})), "entities": array(entity) }))
        }
        "thaus.Command" => obj(json!({
            "timestamp": time,
            "step": { "type": "integer", "minimum": 0 },
            "X": { "type": "number", "description": "surge force (N), body x forward" },
            "Y": { "type": "number", "description": "sway force (N), body y right" },
            "N": { "type": "number", "description": "yaw moment (N·m), clockwise seen from above" },
        })),
        "thaus.PlannerStatus" => obj(json!({
            "timestamp": time,
            "step": { "type": "integer", "minimum": 0 },
            "status": { "type": "string", "enum": STATUSES },
            "code": {
                "type": "integer",
                "description": "the status's index in the enum of `status`, for a plot",
            },
            "fallback": { "type": ["string", "null"] },
            "solve_time_us": { "type": ["number", "null"], "description": "µs" },
        })),
        other => unreachable!("no schema {other}"),
    };
    let mut body = body;
    body["title"] = Value::from(name);
    body
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_points_lie_on_the_95_percent_contour() {
        let mean = Vector2::new(1.0, -2.0);
        let cov = Matrix2::new(0.5, 0.2, 0.2, 0.3);
        let pts = ellipse_points(&mean, &cov);
        assert_eq!(pts.len(), ELLIPSE_POINTS);
        let inv = cov.try_inverse().unwrap();
        for p in pts {
            // Back to NED, then the Mahalanobis radius.
            let d = frame::position(&p) - mean;
            let m2 = (d.transpose() * inv * d)[0];
            assert!((m2 - ellipse_k2()).abs() < 1e-12, "{m2}");
        }
        assert!(ellipse_points(&mean, &Matrix2::new(1.0, 2.0, 2.0, 1.0)).is_empty());
    }

    #[test]
    fn times_out_of_range_are_refused() {
        assert_eq!(nanoseconds(1.5).unwrap(), 1_500_000_000);
        assert!(nanoseconds(-0.1).is_err());
        assert!(nanoseconds(f64::NAN).is_err());
        assert!(nanoseconds(1e11).is_err());
    }
}
