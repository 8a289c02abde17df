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

/// `summary.csv` text `summary` (one line per record after the header, in the order of
/// `records`) with the columns `err_q` and `err_dq` appended: RMS over the joints of an arm
/// with n joints, empty for a two-link run.
pub(crate) fn with_joint_columns(summary: &str, records: &[RunRecord]) -> String {
    let mut out = String::with_capacity(summary.len() + 32 * (records.len() + 1));
    let mut lines = summary.lines();
    if let Some(header) = lines.next() {
        out.push_str(header);
        out.push_str(",err_q,err_dq\n");
    }
    for (line, r) in lines.zip(records) {
        let (q, dq) = r.joints.as_ref().map_or((f64::NAN, f64::NAN), |j| (j.err_q(), j.err_dq()));
        out.push_str(line);
        out.push(',');
        out.push_str(&super::num(q));
        out.push(',');
        out.push_str(&super::num(dq));
        out.push('\n');
    }
    out
}
