//! Mechanism model files (`models/<name>.toml`): the primary arm's inertia at the design
//! posture, the motors, and optional design choices. Units: SI (kg m^2, N m).

mod file;
pub use file::VerifySection;

use crate::arm::{self, ArmReading, AxisTolerances, ChainChoice, PrimaryArm};
use crate::error::{InputError, Result};
use crate::spec::{GearSettings, MAX_DOF, MotorRating, Plant};
pub use file::{DesignSection, FreeChoice, ModelFile, MotorsSection, PrimarySection};
use nalgebra::DMatrix;
use std::path::{Path, PathBuf};

/// A validated model.
#[derive(Debug, Clone)]
pub struct Model {
    /// Where it was read from.
    pub path: PathBuf,
    /// Name from the file.
    pub name: String,
    /// Joint-space inertia of the primary links at the design posture, kg m^2.
    pub m_p: DMatrix<f64>,
    /// The primary arm and its design posture (rad), when the model names a URDF.
    pub arm: Option<(PrimaryArm, Vec<f64>)>,
    /// What reading the URDF did (chain, merged bodies, repairs, warnings).
    pub reading: Option<ArmReading>,
    /// Tolerances of the axis classification of the gear-train layout.
    pub axis_tolerances: AxisTolerances,
    /// Input-link inertias, kg m^2 (W's diagonal).
    pub input_inertia: Vec<f64>,
    /// Motor directions, +1 or -1.
    pub direction: Vec<i8>,
    /// Structure label fixed by the model, if any (resolved and checked admissible by
    /// the design stage, `design::design`).
    pub structure: Option<String>,
    /// Free parameters fixed by the model.
    pub free: Vec<FreeChoice>,
    /// Whether the gear-aware match (`train::matching`) follows the paper's match.
    pub gear_match: bool,
    /// Gear-train layout choices.
    pub gears: GearSettings,
    /// Torque limit of each motor as the model gives it, N m (None: from the URDF's
    /// `effort` limits, see [`Model::ratings`]).
    pub torque_max: Option<Vec<f64>>,
    /// Preload as a fraction of each motor's torque limit.
    pub preload_fraction: f64,
    /// The plant profile its `[plant]` table asks for (None: no table).
    pub plant: Option<Plant>,
    /// Its `[verify]` table as written (`verify::Policy::from_section` validates it).
    pub verify: file::VerifySection,
}

/// Torque limit of every motor when neither the model nor the URDF's `effort` gives one, N m.
pub const DEFAULT_TORQUE_MAX: f64 = 1.0;

impl Model {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.m_p.nrows()
    }

    /// Torque limit and preload of each motor of a drive with structure matrix `a`: the
    /// limits the model gives; otherwise, where every joint of the URDF chain states an
    /// `effort` limit (N m, > 0), the largest common limit with which no joint's torque
    /// `sum_k |A_jk| xi_max` exceeds its effort, `min_j effort_j / sum_k |A_jk|`; otherwise
    /// [`DEFAULT_TORQUE_MAX`].
    pub fn ratings(&self, a: &DMatrix<f64>) -> Vec<MotorRating> {
        let limits = self.torque_max.clone().unwrap_or_else(|| {
            vec![self.effort_torque_max(a).unwrap_or(DEFAULT_TORQUE_MAX); a.ncols()]
        });
        limits
            .iter()
            .map(|&t| MotorRating {
                torque_max: t,
                preload: self.preload_fraction * t,
            })
            .collect()
    }

    /// `min_j effort_j / sum_k |A_jk|` (N m), if every joint states an effort.
    pub fn effort_torque_max(&self, a: &DMatrix<f64>) -> Option<f64> {
        let (arm, _) = self.arm.as_ref()?;
        let effort: Vec<f64> = arm.joints.iter().map(|j| j.limit[2]).collect();
        if effort.len() != a.nrows() || effort.iter().any(|e| !(e.is_finite() && *e > 0.0)) {
            return None;
        }
        (0..a.nrows())
            .map(|j| effort[j] / a.row(j).iter().map(|x| x.abs()).sum::<f64>())
            .reduce(f64::min)
    }
}

/// Read and validate a model file.
pub fn load(path: &Path) -> Result<Model> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(format!("cannot read the model file: {e}"))
            .in_file(path)
            .fix("give the path of a model TOML file, e.g. models/chen-yao-3dof.toml")
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse_in(&text, base)
        .map_err(|e| e.in_file(path))
        .map(|mut m| {
            m.path = path.to_path_buf();
            m
        })
}

/// Parse and validate model text; a URDF path is relative to the working directory.
pub fn parse(text: &str) -> Result<Model> {
    parse_in(text, Path::new("."))
}

/// Parse and validate model text whose relative paths start at `base` (errors carry no
/// model file name; errors in a URDF name the URDF).
pub fn parse_in(text: &str, base: &Path) -> Result<Model> {
    let file: ModelFile = toml::from_str(text).map_err(|e| {
        InputError::new(format!("malformed model file: {}", e.message().trim()))
            .field(toml_location(text, e.span()))
            .fix("see the model file format in docs/models.md")
    })?;
    validate(file, base)
}

/// M_p, the arm at its posture (with `urdf`) and what reading the URDF did.
type PrimaryParts = (
    DMatrix<f64>,
    Option<(PrimaryArm, Vec<f64>)>,
    Option<ArmReading>,
);

/// M_p from the `[primary]` section: given directly, or from the URDF at the posture.
fn primary_inertia(p: &PrimarySection, base: &Path) -> Result<PrimaryParts> {
    match (&p.mass_matrix, &p.urdf) {
        (Some(_), Some(_)) | (None, None) => Err(InputError::new("give either mass_matrix or urdf (with posture), not both or neither")
            .field("primary")
            .fix("M_p at the design posture as `mass_matrix`, or the primary arm as `urdf` and `posture`")),
        (Some(rows), None) => {
            for (field, given) in [
                ("posture", p.posture.is_some()),
                ("base", p.base.is_some()),
                ("tip", p.tip.is_some()),
            ] {
                if given {
                    return Err(InputError::new(format!("{field} is only used with urdf")).field(format!("primary.{field}")));
                }
            }
            let n = rows.len();
            if n == 0 || n > MAX_DOF {
                return Err(InputError::new(format!("M_p has {n} rows; rbr designs mechanisms with 1 to {MAX_DOF} joints"))
                    .field("primary.mass_matrix"));
            }
            if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != n) {
                return Err(InputError::new(format!("M_p must be square: row {} has {} values, expected {n}", i + 1, r.len()))
                    .field("primary.mass_matrix")
                    .fix("write one row of n numbers per joint"));
            }
            let scale = p.mass_matrix_scale;
            if !(scale.is_finite() && scale > 0.0) {
                return Err(InputError::new(format!("must be a positive finite number, got {scale}")).field("primary.mass_matrix_scale"));
            }
            let m = DMatrix::from_fn(n, n, |i, j| rows[i][j] * scale);
            check_mass_matrix(&m).map_err(|e| e.field("primary.mass_matrix"))?;
            Ok((m, None, None))
        }
        (None, Some(urdf)) => {
            let path = base.join(urdf);
            let choice = ChainChoice {
                base: p.base.clone(),
                tip: p.tip.clone(),
                beyond_tip: p.beyond_tip,
                repair_inertia: p.repair_inertia,
            };
            let (arm, reading) = arm::read_urdf(&path, &choice)?;
            let q = p.posture.clone().ok_or_else(|| {
                InputError::new("a URDF arm needs its design posture").field("primary.posture").fix(format!("give {} joint angles in rad", arm.dof()))
            })?;
            if q.len() != arm.dof() {
                return Err(InputError::new(format!("{} angles given for {} joints of {} (`{}` to `{}`)", q.len(), arm.dof(), path.display(), reading.base, reading.tip))
                    .field("primary.posture")
                    .fix("one angle (rad) per revolute joint, base first"));
            }
            if q.iter().any(|v| !v.is_finite()) {
                return Err(InputError::new("angles must be finite numbers (rad)").field("primary.posture"));
            }
            // A URDF writes no limit as lower >= upper (continuous joints, or 0 0).
            if let Some((j, joint)) = arm.joints.iter().enumerate().find(|(j, joint)| {
                let [lower, upper, ..] = joint.limit;
                lower < upper && !(lower..=upper).contains(&q[*j])
            }) {
                return Err(InputError::new(format!(
                    "posture angle {} = {} rad is outside joint `{}`'s limits [{}, {}] in {}",
                    j + 1,
                    q[j],
                    joint.name,
                    joint.limit[0],
                    joint.limit[1],
                    path.display()
                ))
                .field("primary.posture")
                .fix("give a posture inside the joint limits, or correct the URDF's <limit>"));
            }
            let m = arm.mass_matrix(&q);
            check_mass_matrix(&m).map_err(|e| e.field("primary.urdf").in_file(&path))?;
            Ok((m, Some((arm, q)), Some(reading)))
        }
    }
}

/// The plant of a `[plant]` table: its profile with the values it overrides, each checked.
fn plant(section: &file::PlantSection) -> Result<Plant> {
    let mut p = match section.profile.as_deref() {
        None | Some("ideal") => Plant::ideal(),
        Some("realistic") => Plant::realistic(),
        Some(other) => {
            return Err(InputError::new(format!("unknown plant profile `{other}`"))
                .field("plant.profile")
                .fix("give \"ideal\" or \"realistic\""));
        }
    };
    let within = |value: Option<f64>, field: &str, lo: f64, hi: f64| -> Result<Option<f64>> {
        match value {
            Some(x) if !(x.is_finite() && (lo..=hi).contains(&x)) => {
                Err(InputError::new(format!("{x} is out of range"))
                    .field(field)
                    .fix(format!("give a value from {lo} to {hi}")))
            }
            v => Ok(v),
        }
    };
    if let Some(x) = within(section.mesh_loss, "plant.mesh_loss", 0.0, 0.1)? {
        p.mesh_loss = x;
    }
    if let Some(x) = within(
        section.bearing_friction,
        "plant.bearing_friction",
        0.0,
        0.05,
    )? {
        p.bearing_friction = x;
    }
    if let Some(x) = within(section.inertia_error, "plant.inertia_error", -0.5, 0.5)? {
        p.inertia_error = x;
    }
    if let Some(latency) = section.latency {
        if latency > 10 {
            return Err(
                InputError::new(format!("{latency} periods of latency is out of range"))
                    .field("plant.latency")
                    .fix("give 0 to 10 controller periods (0.2 ms each)"),
            );
        }
        p.latency = latency;
    }
    p.bearing_viscous = section.bearing_viscous.unwrap_or(p.bearing_viscous);
    p.joint_counts = section.joint_counts.unwrap_or(p.joint_counts);
    p.motor_counts = section.motor_counts.unwrap_or(p.motor_counts);
    Ok(p)
}

fn toml_location(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(r) => {
            let line = text[..r.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}")
        }
        None => "file".into(),
    }
}

fn validate(file: ModelFile, base: &Path) -> Result<Model> {
    let tolerances = AxisTolerances {
        angle: file.primary.axis_angle_tolerance,
        distance: file.primary.axis_distance_tolerance,
    };
    for (field, v) in [
        ("axis_angle_tolerance", tolerances.angle),
        ("axis_distance_tolerance", tolerances.distance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(InputError::new(format!("{v} must be a positive number"))
                .field(format!("primary.{field}")));
        }
    }
    let (m_p, arm, reading) = primary_inertia(&file.primary, base)?;
    let n = m_p.nrows();
    let k = n + 1;
    let w = &file.motors.input_inertia;
    if w.len() != k {
        return Err(InputError::new(format!(
            "{} values given, expected {k} (one per motor: n+1 for {n} joints)",
            w.len()
        ))
        .field("motors.input_inertia"));
    }
    if let Some((i, v)) = w
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v > 0.0))
    {
        return Err(InputError::new(format!(
            "input link {} has inertia {v}; it must be a positive finite number (kg m^2)",
            i + 1
        ))
        .field("motors.input_inertia"));
    }
    let d = &file.motors.direction;
    if d.len() != k {
        return Err(InputError::new(format!(
            "{} values given, expected {k} (one per motor)",
            d.len()
        ))
        .field("motors.direction"));
    }
    if let Some((i, v)) = d.iter().enumerate().find(|(_, v)| v.abs() != 1) {
        return Err(
            InputError::new(format!("motor {} has direction {v}", i + 1))
                .field("motors.direction")
                .fix("use +1 or -1 (the sign of the motor's torque along its axis)"),
        );
    }
    let structure = file.design.structure.clone();
    if !file.design.free.is_empty() && structure.is_none() {
        return Err(
            InputError::new("free parameters are given without a structure")
                .field("design.free")
                .fix("name the structure in design.structure (its free parameters depend on it)"),
        );
    }
    for (idx, f) in file.design.free.iter().enumerate() {
        let field = format!("design.free[{idx}]");
        if !(1..=n).contains(&f.joint) {
            return Err(
                InputError::new(format!("joint {} is not in 1..={n}", f.joint)).field(field),
            );
        }
        for l in [f.line, f.reference_line] {
            if !(1..=k).contains(&l) {
                return Err(InputError::new(format!("line {l} is not in 1..={k}")).field(field));
            }
        }
        if f.line == f.reference_line {
            return Err(InputError::new("line and reference_line must differ").field(field));
        }
        if !(f.share_ratio.is_finite() && f.share_ratio > 0.0) {
            return Err(InputError::new(format!(
                "share_ratio {} must be a positive finite number",
                f.share_ratio
            ))
            .field(field));
        }
    }
    let torque_max = file.motors.torque_max.clone();
    if let Some(t) = &torque_max
        && (t.len() != k || t.iter().any(|t| !(t.is_finite() && *t > 0.0)))
    {
        return Err(InputError::new(format!(
            "expected {k} positive torques (N m), one per motor"
        ))
        .field("motors.torque_max"));
    }
    let fraction = file.motors.preload_fraction;
    if !(fraction > 0.0 && fraction <= 0.10) {
        return Err(
            InputError::new(format!("preload fraction {fraction} must be in (0, 0.10]"))
                .field("motors.preload_fraction"),
        );
    }
    check_gears(&file.gears)?;
    Ok(Model {
        path: PathBuf::new(),
        gears: file.gears.clone(),
        torque_max,
        preload_fraction: fraction,
        plant: file.plant.as_ref().map(plant).transpose()?,
        verify: file.verify.clone(),
        name: file.name,
        m_p,
        arm,
        reading,
        axis_tolerances: tolerances,
        input_inertia: w.clone(),
        direction: d.iter().map(|&v| v as i8).collect(),
        structure,
        free: file.design.free.clone(),
        gear_match: file.design.gear_match,
    })
}

/// A joint-space inertia must be finite, symmetric and positive definite.
pub fn check_mass_matrix(m: &DMatrix<f64>) -> Result<()> {
    if let Some(((i, j), v)) = m
        .iter()
        .enumerate()
        .map(|(idx, v)| ((idx % m.nrows(), idx / m.nrows()), v))
        .find(|(_, v)| !v.is_finite())
    {
        return Err(
            InputError::new(format!("element ({},{}) is {v}", i + 1, j + 1))
                .fix("every element must be a finite number"),
        );
    }
    let n = m.nrows();
    let size = m.diagonal().amax();
    for i in 0..n {
        for j in i + 1..n {
            if (m[(i, j)] - m[(j, i)]).abs() > 1e-9 * size {
                return Err(InputError::new(format!(
                    "M_p is not symmetric: ({},{}) = {} but ({},{}) = {}",
                    i + 1,
                    j + 1,
                    m[(i, j)],
                    j + 1,
                    i + 1,
                    m[(j, i)]
                ))
                .fix("an inertia matrix is symmetric; write the same value in both places"));
            }
        }
    }
    if m.clone().cholesky().is_none() || m.diagonal().iter().any(|&v| v <= 0.0) {
        return Err(InputError::new("M_p is not positive definite")
            .fix("a joint-space inertia has positive kinetic energy for every motion; check the values and their signs"));
    }
    Ok(())
}

/// Gear settings must be physical: positive modules, density, widths, stiffness; tooth
/// limits ordered; tolerance in (0, 1).
fn check_gears(g: &GearSettings) -> Result<()> {
    let bad = |field: &str, msg: String| Err(InputError::new(msg).field(format!("gears.{field}")));
    if g.modules.is_empty() || g.modules.iter().any(|m| !(m.is_finite() && *m > 0.0)) {
        return bad("modules", "give one or more positive modules (m)".into());
    }
    for (field, v) in [
        ("motor_module", g.motor_module),
        ("density", g.density),
        ("face_width_modules", g.face_width_modules),
        ("stiffness_per_width", g.stiffness_per_width),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(field, format!("{v} must be a positive number"));
        }
    }
    if !(g.backlash_modules.is_finite() && g.backlash_modules > 0.0) {
        return bad(
            "backlash_modules",
            "backlash must be positive: the simulation keeps it on every mesh".into(),
        );
    }
    if !(g.damping_ratio.is_finite() && g.damping_ratio >= 0.0) {
        return bad(
            "damping_ratio",
            format!("{} must be zero or positive", g.damping_ratio),
        );
    }
    let t = &g.teeth;
    if t.min < 6 || t.min > t.max {
        return bad(
            "teeth",
            format!(
                "tooth limits {}..{} must satisfy 6 <= min <= max",
                t.min, t.max
            ),
        );
    }
    if !(t.tolerance > 0.0 && t.tolerance < 1.0) || t.max_stages == 0 {
        return bad(
            "teeth",
            "tolerance must be in (0, 1) and max_stages at least 1".into(),
        );
    }
    Ok(())
}
