//! The files of a run of an arm with n joints (docs/outputs.md): `joints.csv`, one row per run
//! and joint, and the `err_q`, `err_dq` columns `summary.csv` gains.

use crate::aggregate::RunRecord;

/// One row of `joints.csv`: one joint of one run (long format, so a plan mixing arms has one
/// header).
#[derive(Debug, Clone, Default, serde::Serialize)]
struct JointRow<'a> {
    scenario: &'a str,
    cell: &'a str,
    estimator: &'a str,
    seed: u64,
    joint: &'a str,
    #[serde(serialize_with = "shortest")]
    est_rmse_q: f64,
    #[serde(serialize_with = "shortest")]
    est_rmse_dq: f64,
    #[serde(serialize_with = "shortest")]
    track_rmse_q: f64,
    #[serde(serialize_with = "shortest")]
    u_rms: f64,
}

fn shortest<S: serde::Serializer>(v: &f64, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(&super::num(*v))
}

/// `joints.csv` of `records` (the runs of arms with n joints; the others have no rows), the
/// cells' scenario names and labels given by `cell`.
pub(crate) fn joints_csv<'a>(records: &'a [RunRecord], cell: impl Fn(usize) -> (&'a str, &'a str)) -> String {
    let mut rows = Vec::new();
    for r in records {
        let Some(j) = &r.joints else { continue };
        let (scenario, label) = cell(r.cell);
        for (k, joint) in j.names.iter().enumerate() {
            rows.push(JointRow {
                scenario,
                cell: label,
                estimator: &r.estimator,
                seed: r.seed,
                joint,
                est_rmse_q: j.est_rmse_q[k],
                est_rmse_dq: j.est_rmse_dq[k],
                track_rmse_q: j.track_rmse_q[k],
                u_rms: j.u_rms[k],
            });
        }
    }
    super::csv_file(&rows)
}

/// The columns `summary.csv` gains in a plan with an arm with n joints.
pub(crate) use crate::aggregate::JOINT_COLUMNS;

/// `summary.csv` text `summary` (one line per record after the header, in the order of
/// `records`) with the columns `err_q` and `err_dq` appended: RMS over the joints of an arm
/// with n joints, empty for a two-link run.
pub(crate) fn with_joint_columns(summary: &str, records: &[RunRecord]) -> String {
    let mut out = String::with_capacity(summary.len() + 32 * (records.len() + 1));
    let mut lines = summary.lines();
    if let Some(header) = lines.next() {
        out.push_str(header);
        out.push(',');
        out.push_str(&JOINT_COLUMNS.join(","));
        out.push('\n');
    }
    for (line, r) in lines.zip(records) {
        let [q, dq] = r.joint_err().unwrap_or([f64::NAN; 2]);
        out.push_str(line);
        out.push(',');
        out.push_str(&super::num(q));
        out.push(',');
        out.push_str(&super::num(dq));
        out.push('\n');
    }
    out
}

/// The `err_q`, `err_dq` columns of `summary.csv` text holding `rows` rows: per row, Some when
/// both are filled (an arm with n joints), None when empty (a two-link run) or when the file
/// has no such columns.
///
/// # Errors
/// The line of a value that is not a number, or of one column filled without the other.
pub(crate) fn read_joint_columns(
    summary: &str,
    rows: usize,
) -> std::result::Result<Vec<Option<[f64; 2]>>, String> {
    let mut rd = csv::ReaderBuilder::new().from_reader(summary.as_bytes());
    let header = rd.headers().map_err(|e| e.to_string())?.clone();
    let (Some(q), Some(dq)) =
        (header.iter().position(|h| h == "err_q"), header.iter().position(|h| h == "err_dq"))
    else {
        return Ok(vec![None; rows]);
    };
    let mut out = Vec::with_capacity(rows);
    for (k, rec) in rd.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| format!("line {line}: {e}"))?;
        let value = |i: usize| -> std::result::Result<Option<f64>, String> {
            match rec.get(i).unwrap_or("") {
                "" => Ok(None),
                v => v
                    .parse::<f64>()
                    .map(Some)
                    .map_err(|_| format!("line {line}, column {}: `{v}` is not a number", &header[i])),
            }
        };
        out.push(match (value(q)?, value(dq)?) {
            (Some(a), Some(b)) => Some([a, b]),
            (None, None) => None,
            _ => return Err(format!("line {line}: err_q and err_dq are filled together or not at all")),
        });
    }
    Ok(out)
}

/// One row of `joints.csv` as read back.
#[derive(Debug, Clone, serde::Deserialize)]
struct JointRowOwned {
    scenario: String,
    cell: String,
    estimator: String,
    seed: u64,
    joint: String,
    #[serde(deserialize_with = "nan_if_empty")]
    est_rmse_q: f64,
    #[serde(deserialize_with = "nan_if_empty")]
    est_rmse_dq: f64,
    #[serde(deserialize_with = "nan_if_empty")]
    track_rmse_q: f64,
    #[serde(deserialize_with = "nan_if_empty")]
    u_rms: f64,
}

fn nan_if_empty<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    use serde::Deserialize;
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

/// Per-joint metrics of runs keyed by (scenario, cell, estimator, seed).
pub(crate) type JointRuns =
    std::collections::BTreeMap<(String, String, String, u64), crate::joints::JointMetrics>;

/// The runs of a `joints.csv` text (what [`joints_csv`] wrote), keyed by (scenario, cell,
/// estimator, seed), each with its joints in file order.
///
/// # Errors
/// The line of a row that does not read.
pub(crate) fn read_joints_csv(text: &str) -> std::result::Result<JointRuns, String> {
    let mut out: std::collections::BTreeMap<_, crate::joints::JointMetrics> =
        std::collections::BTreeMap::new();
    let mut rd = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    for (k, row) in rd.deserialize::<JointRowOwned>().enumerate() {
        let r = row.map_err(|e| format!("line {}: {e}", k + 2))?;
        let m = out.entry((r.scenario, r.cell, r.estimator, r.seed)).or_insert_with(|| {
            crate::joints::JointMetrics {
                names: Vec::new(),
                est_rmse_q: Vec::new(),
                est_rmse_dq: Vec::new(),
                track_rmse_q: Vec::new(),
                u_rms: Vec::new(),
            }
        });
        m.names.push(r.joint);
        m.est_rmse_q.push(r.est_rmse_q);
        m.est_rmse_dq.push(r.est_rmse_dq);
        m.track_rmse_q.push(r.track_rmse_q);
        m.u_rms.push(r.u_rms);
    }
    Ok(out)
}
