//! `--grid KEY=V1,V2,…`: the cartesian product of axes, in a fixed order (first axis slowest).

use crate::{Error, Result};

/// One grid axis: a dotted key and its values.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridAxis {
    /// Dotted scenario key.
    pub key: String,
    /// Values as typed on the command line (each a TOML value or a bare word).
    pub values: Vec<String>,
}

impl GridAxis {
    /// Parses `KEY=V1,V2,…`; commas inside `[…]` do not split (`torque=[1,0.5],[2,1]`).
    ///
    /// # Errors
    /// A missing `=` or an empty value list.
    pub fn parse(text: &str) -> Result<Self> {
        let (key, rest) = text
            .split_once('=')
            .ok_or_else(|| Error::Usage(format!("--grid `{text}`: expected KEY=V1,V2,…")))?;
        let mut values = Vec::new();
        let (mut depth, mut cur) = (0_i32, String::new());
        for ch in rest.chars() {
            match ch {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ => {}
            }
            if ch == ',' && depth == 0 {
                values.push(std::mem::take(&mut cur).trim().to_string());
            } else {
                cur.push(ch);
            }
        }
        values.push(cur.trim().to_string());
        if values.iter().any(String::is_empty) {
            return Err(Error::Usage(format!("--grid `{text}`: empty value")));
        }
        Ok(Self { key: key.trim().to_string(), values })
    }
}

/// Most cells a grid may have.
pub const MAX_CELLS: usize = 1_000_000;

/// Two grid values are one value when equal as TOML values, integers and floats compared as
/// numbers (`1` and `1.0`). Exact equality is meant: a duplicate is the same number twice.
#[allow(clippy::float_cmp)]
fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer};
    match (a, b) {
        (Integer(x), Float(y)) | (Float(y), Integer(x)) => (*x as f64) == *y,
        (Float(x), Float(y)) => x == y,
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q)),
        _ => a == b,
    }
}

/// The product of axes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Grid {
    /// Axes in command-line order.
    pub axes: Vec<GridAxis>,
}

impl Grid {
    /// Number of cells (1 for no axes; `usize::MAX` when the product overflows, which
    /// [`Grid::validate`] rejects).
    pub fn len(&self) -> usize {
        self.axes.iter().try_fold(1_usize, |n, a| n.checked_mul(a.values.len())).unwrap_or(usize::MAX)
    }

    /// Rejects a key given twice, a value given twice on one axis (as TOML values: `1.0` and
    /// `1.00` are one value), and more than [`MAX_CELLS`] cells.
    ///
    /// # Errors
    /// [`Error::Usage`] naming the key or value.
    pub fn validate(&self) -> Result<()> {
        for (k, a) in self.axes.iter().enumerate() {
            if self.axes[..k].iter().any(|b| b.key == a.key) {
                return Err(Error::Usage(format!(
                    "--grid {} is given twice: give all its values in one --grid",
                    a.key
                )));
            }
            let parsed: Vec<toml::Value> = a.values.iter().map(|v| crate::scenario::parse_value(v)).collect();
            for (i, v) in parsed.iter().enumerate() {
                if let Some(j) = parsed[..i].iter().position(|w| same_value(v, w)) {
                    let also = if a.values[i] == a.values[j] {
                        String::new()
                    } else {
                        format!(" (as `{}` too)", a.values[j])
                    };
                    return Err(Error::Usage(format!(
                        "--grid {}: value `{}` is given twice{also}; each cell must be distinct",
                        a.key, a.values[i]
                    )));
                }
            }
        }
        if self.len() > MAX_CELLS {
            return Err(Error::Usage(format!(
                "--grid: {} axes give more than {MAX_CELLS} cells",
                self.axes.len()
            )));
        }
        Ok(())
    }

    /// True when there are no cells (never: an empty grid has one cell).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The (key, value) assignments of cell `index` (first axis slowest).
    pub fn cell(&self, index: usize) -> Vec<(String, String)> {
        let mut rem = index;
        let mut out = vec![(String::new(), String::new()); self.axes.len()];
        for (slot, axis) in out.iter_mut().zip(&self.axes).rev() {
            let n = axis.values.len();
            *slot = (axis.key.clone(), axis.values[rem % n].clone());
            rem /= n;
        }
        out
    }

    /// A readable label of cell `index`: `plant.m2=1.5;controller.kd=9` (empty for no axes).
    pub fn label(&self, index: usize) -> String {
        self.cell(index).iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(";")
    }
}
