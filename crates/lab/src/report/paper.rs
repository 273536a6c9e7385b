//! The paper's numbers the report compares against (Tables 3-10), parsed from the
//! embedded `config/reference/paper-tables.toml` (the same file the reference tests read).
//! Values stay in the units of the paper's tables (1e8 N/m, %, mm, degrees): they are
//! only printed and plotted, never fed to the model.

use serde::Deserialize;

const TEXT: &str = include_str!("../../../../config/reference/paper-tables.toml");

/// One row of a stiffness table: the case letter, the swept parameter's value (`None`
/// for the healthy row of Table 7, which has no position), and the IM/FEM values.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperCase {
    pub case: String,
    pub value: Option<f64>,
    /// Table 5's second parameter: the depth at the crack's end (mm).
    pub end_depth_mm: Option<f64>,
    pub im_mean_1e8: Option<f64>,
    pub im_reduction_pct: f64,
    pub fem_mean_1e8: Option<f64>,
    pub fem_reduction_pct: Option<f64>,
}

/// Tables 3/4 (depth), 5/6 (width), 7/8 (position), 9/10 (direction), and the base case.
#[derive(Debug, Clone)]
pub struct PaperTables {
    pub depth: Vec<PaperCase>,
    pub width: Vec<PaperCase>,
    pub position: Vec<PaperCase>,
    pub direction: Vec<PaperCase>,
    /// Healthy mean of the 55/75 pair, IM and FEM (1e8 N/m).
    pub healthy_im_1e8: f64,
    pub healthy_fem_1e8: f64,
    pub q1_max_mm: f64,
    /// Table 1's pairs (Figure 3): teeth, module, face width and hub bore radius.
    pub validation_pairs: Vec<ValidationPair>,
    /// The paper's qualitative claims (Sections 4 and 6), by topic.
    pub qualitative: std::collections::BTreeMap<String, String>,
}

/// A Table 1 pair: both gears alike.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ValidationPair {
    pub teeth: [u32; 2],
    pub module_mm: f64,
    pub face_width_mm: f64,
    pub hub_bore_radius_mm: f64,
}

#[derive(Deserialize)]
struct Raw {
    qualitative: std::collections::BTreeMap<String, String>,
    validation_pairs: std::collections::BTreeMap<String, ValidationPair>,
    depth_cases: Vec<RawCase>,
    width_cases: Vec<RawCase>,
    position_cases: Vec<RawCase>,
    direction_cases: Vec<RawCase>,
    crack_reference: RawReference,
}

#[derive(Deserialize)]
struct RawReference {
    q1_max_mm: f64,
}

#[derive(Deserialize)]
struct RawCase {
    case: String,
    depth_mm: Option<f64>,
    crack_width_mm: Option<f64>,
    end_depth_mm: Option<f64>,
    position_deg: Option<toml::Value>,
    direction_deg: Option<f64>,
    im_mean_1e8_n_per_m: Option<f64>,
    im_reduction_pct: f64,
    fem_mean_1e8_n_per_m: Option<f64>,
    fem_reduction_pct: Option<f64>,
}

impl RawCase {
    /// The row with the swept parameter picked by `value`.
    fn into_case(self, value: impl Fn(&RawCase) -> Option<f64>) -> PaperCase {
        let value = value(&self);
        PaperCase {
            case: self.case,
            value,
            end_depth_mm: self.end_depth_mm,
            im_mean_1e8: self.im_mean_1e8_n_per_m,
            im_reduction_pct: self.im_reduction_pct,
            fem_mean_1e8: self.fem_mean_1e8_n_per_m,
            fem_reduction_pct: self.fem_reduction_pct,
        }
    }
}

impl PaperTables {
    /// The embedded tables. The file is part of the crate, so a parse failure is a
    /// build defect; it is still reported as an error, not a panic.
    pub fn embedded() -> Result<Self, String> {
        let raw: Raw = toml::from_str(TEXT).map_err(|e| format!("embedded paper tables: {e}"))?;
        let healthy = raw
            .depth_cases
            .first()
            .ok_or("embedded paper tables: no depth cases")?;
        let healthy_im_1e8 = healthy.im_mean_1e8_n_per_m.unwrap_or(f64::NAN);
        let healthy_fem_1e8 = healthy.fem_mean_1e8_n_per_m.unwrap_or(f64::NAN);
        Ok(PaperTables {
            healthy_im_1e8,
            healthy_fem_1e8,
            q1_max_mm: raw.crack_reference.q1_max_mm,
            validation_pairs: raw.validation_pairs.into_values().collect(),
            qualitative: raw.qualitative,
            depth: raw
                .depth_cases
                .into_iter()
                .map(|c| c.into_case(|c| c.depth_mm))
                .collect(),
            width: raw
                .width_cases
                .into_iter()
                .map(|c| c.into_case(|c| c.crack_width_mm))
                .collect(),
            position: raw
                .position_cases
                .into_iter()
                .map(|c| c.into_case(|c| c.position_deg.as_ref().and_then(toml::Value::as_float)))
                .collect(),
            direction: raw
                .direction_cases
                .into_iter()
                .map(|c| c.into_case(|c| c.direction_deg))
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_tables_parse_with_every_case() {
        let t = PaperTables::embedded().unwrap();
        assert_eq!(t.depth.len(), 4);
        assert_eq!(t.width.len(), 5);
        assert_eq!(t.position.len(), 4);
        assert_eq!(t.direction.len(), 6);
        assert_eq!(t.position[0].value, None);
        assert_eq!(t.direction[4].im_mean_1e8, Some(2.820));
        assert_eq!(t.healthy_im_1e8, 3.582);
        assert_eq!(t.validation_pairs.len(), 2);
        assert_eq!(t.validation_pairs[0].teeth, [22, 22]);
    }
}
