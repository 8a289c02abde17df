//! `arekf-bench plugin NAME`: a built-in (or registered) estimator served over the plug-in
//! protocol as `plugin-NAME` — the reference implementation of the child side.

use super::{
    JOINTS, KIND_END, KIND_STEP, PROTOCOL_VERSIONS, REPLY_BASE_LEN, REQUEST_MAX, STATUS_FAIL_COVARIANCE,
    STATUS_FAIL_NUMERIC, STATUS_NO_COVARIANCE, STATUS_OK, request_len, torque_at,
};
use crate::estimator::{Branch, Estimator, FilterError, MeasureMode, Measurement, Registry};
use crate::math::{Mat4, State, Vec2};
use crate::scenario::{NominalConfig, Scenario, Variance};
use crate::{Error, Result};
use serde_json::{Value, json};
use std::io::{BufRead, Write};

fn bad(what: impl std::fmt::Display) -> Error {
    Error::Usage(format!("plugin: {what}"))
}

fn field<T: serde::de::DeserializeOwned>(v: &Value, key: &str) -> Result<T> {
    serde_json::from_value(v.get(key).cloned().unwrap_or(Value::Null))
        .map_err(|e| bad(format!("init field `{key}`: {e}")))
}

/// The scenario the harness described in an init message (the estimator-visible parts).
fn scenario_of(init: &Value) -> Result<(Scenario, State, Mat4)> {
    let mut sc = Scenario { name: field(init, "scenario")?, ts: field(init, "ts")?, ..Scenario::default() };
    sc.estimator = field(init, "estimator")?;
    let nominal: Value = field(init, "nominal")?;
    let damping: [f64; 2] = field(&nominal, "damping")?;
    let armature: [f64; 2] = field(&nominal, "armature")?;
    // The keys of an arm in any frames are additive: absent, they are Table I's.
    let table_i = NominalConfig::default();
    let or = |key: &str, default: f64| -> Result<f64> {
        if nominal.get(key).is_some() { field(&nominal, key) } else { Ok(default) }
    };
    let or_pair = |key: &str, default: [f64; 2]| -> Result<[f64; 2]> {
        if nominal.get(key).is_some() { field(&nominal, key) } else { Ok(default) }
    };
    sc.nominal = NominalConfig {
        m1: field(&nominal, "m1")?,
        m2: field(&nominal, "m2")?,
        i1: field(&nominal, "I1")?,
        i2: field(&nominal, "I2")?,
        l1: field(&nominal, "l1")?,
        lc1: field(&nominal, "lc1")?,
        lc2: field(&nominal, "lc2")?,
        damping: damping.into(),
        armature: armature.into(),
        g: or("g", table_i.g)?,
        lc1_perp: or("lc1_perp", table_i.lc1_perp)?,
        lc2_perp: or("lc2_perp", table_i.lc2_perp)?,
        gravity_angle: or("gravity_angle", table_i.gravity_angle)?,
        offset: or_pair("offset", table_i.offset)?,
        sign: or_pair("sign", table_i.sign)?,
        ..table_i
    };
    sc.noise.process_filter = Variance::Diagonal(field(init, "q")?);
    sc.noise.measurement_filter = Variance::Diagonal(field(init, "r")?);
    sc.sensor.measure = field(init, "measure")?;
    let x0: [f64; 4] = field(init, "x0")?;
    let p0: [[f64; 4]; 4] = field(init, "p0")?;
    let p0 = Mat4::from_fn(|i, j| p0[i][j]);
    Ok((sc, State::from(x0), p0))
}

/// An estimator's extras as (name, value), in reply order: d1_hat, d2_hat, m2_hat, mu1….
fn extra_values(est: &dyn Estimator) -> Vec<(String, f64)> {
    let x = est.extras();
    let mut v = Vec::new();
    if let Some(d) = x.d_hat {
        v.push(("d1_hat".to_string(), d[0]));
        v.push(("d2_hat".to_string(), d[1]));
    }
    if let Some(m) = x.m2_hat {
        v.push(("m2_hat".to_string(), m));
    }
    for (i, mu) in x.modes().iter().enumerate() {
        v.push((format!("mu{}", i + 1), *mu));
    }
    v
}

/// The protocol version an init message asks for, if this child offered it (`offered`), and
/// its joint count is the arm's.
fn init_version(init: &Value, offered: &[u32]) -> Result<u32> {
    let version: u32 = field(init, "protocol")?;
    if !offered.contains(&version) {
        return Err(bad(format!("init for protocol version {version}; this plug-in offered {offered:?}")));
    }
    if version >= 2 {
        let joints: usize = field(init, "joints")?;
        if joints != JOINTS {
            return Err(bad(format!(
                "init for an arm of {joints} joints; the built-in estimators model {JOINTS}"
            )));
        }
    }
    Ok(version)
}

/// The protocol versions `arekf-bench plugin --protocol` offers: `list` (default: all this
/// build speaks).
///
/// # Errors
/// A version this build does not speak.
pub(crate) fn offered_versions(list: &[u32]) -> Result<Vec<u32>> {
    if list.is_empty() {
        return Ok(PROTOCOL_VERSIONS.to_vec());
    }
    match list.iter().find(|v| !PROTOCOL_VERSIONS.contains(v)) {
        Some(v) => Err(bad(format!("--protocol {v}: this build speaks versions {PROTOCOL_VERSIONS:?}"))),
        None => Ok(list.to_vec()),
    }
}

/// Serves estimator `name` of `registry` on `input`/`output` until EOF, offering the protocol
/// versions `offered` in its hello: the child side of the protocol.
///
/// # Errors
/// An unknown estimator, an init the estimator cannot be built from, or I/O on the pipes.
pub(crate) fn serve(
    registry: &Registry,
    name: &str,
    offered: &[u32],
    input: &mut dyn BufRead,
    output: &mut dyn Write,
) -> Result<()> {
    if name == "truth" {
        return Err(bad("`truth` is an oracle fed the true state: it cannot run outside the harness"));
    }
    let Some(entry) = registry.get(name) else {
        return Err(bad(format!(
            "unknown estimator `{name}`: expected one of {}",
            registry.names().collect::<Vec<_>>().join(", ")
        )));
    };
    let io = |e: std::io::Error| bad(format!("pipe: {e}"));
    let hello = json!({"protocol": offered, "name": format!("plugin-{name}")});
    writeln!(output, "{hello}").and_then(|()| output.flush()).map_err(io)?;
    let mut line = String::new();
    let mut buf = [0u8; REQUEST_MAX * 8];
    let mut reply: Vec<u8> = Vec::new();
    loop {
        line.clear();
        if input.read_line(&mut line).map_err(io)? == 0 {
            return Ok(());
        }
        let init: Value =
            serde_json::from_str(line.trim_end()).map_err(|e| bad(format!("init line: {e}")))?;
        let built = init_version(&init, offered).and_then(|version| {
            let (sc, x0, p0) = scenario_of(&init)?;
            let cfg = sc.estimator_config();
            cfg.validate()?;
            let est = entry.build(&cfg, sc.estimator.tuning.get(name))?;
            Ok((est, x0, p0, cfg.process.ts, version))
        });
        let (mut est, x0, p0, ts, version) = match built {
            Ok(b) => b,
            Err(e) => {
                let r = json!({"ok": false, "error": e.to_string()});
                writeln!(output, "{r}").and_then(|()| output.flush()).map_err(io)?;
                continue;
            }
        };
        est.reset(x0.as_slice(), crate::estimator::view4(&p0));
        let extras: Vec<String> = extra_values(est.as_ref()).into_iter().map(|(n, _)| n).collect();
        let r = json!({"ok": true, "extras": extras});
        writeln!(output, "{r}").and_then(|()| output.flush()).map_err(io)?;
        reply.resize((REPLY_BASE_LEN + extras.len()) * 8, 0);
        let req = &mut buf[..request_len(version) * 8];
        let at = torque_at(version);
        let mut failed = false;
        loop {
            // EOF between frames: the harness is done with this child.
            if input.fill_buf().map_err(io)?.is_empty() {
                return Ok(());
            }
            input.read_exact(req).map_err(io)?;
            let v = |i: usize| f64::from_le_bytes(req[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
            let kind = v(0);
            if kind == KIND_END {
                break;
            }
            if kind != KIND_STEP {
                return Err(bad(format!("frame kind {kind} is neither 1 (step) nor 0 (end of run)")));
            }
            // Version 2 carries the period; every version 1 step is Ts.
            let dt = if version >= 2 { v(2) } else { ts };
            let u = Vec2::new(v(at), v(at + 1));
            let m = v(at + JOINTS) as usize;
            let y = at + JOINTS + 1;
            let z = (m > 0).then(|| {
                let mode = if m == 2 { MeasureMode::Position } else { MeasureMode::Full };
                Measurement::new(mode, &[v(y), v(y + 1), v(y + 2), v(y + 3)][..mode.dim()])
            });
            let result =
                if failed { Err(FilterError::NonFinite) } else { est.step(u.as_slice(), dt, z.as_ref()) };
            let x = crate::estimator::state_of(est.estimate());
            let cov = est.covariance().map(crate::estimator::mat4_of);
            let p = cov.unwrap_or_else(Mat4::zeros);
            let status = match result {
                Err(
                    FilterError::CovarianceNotPositiveDefinite | FilterError::InnovationNotPositiveDefinite,
                ) => STATUS_FAIL_COVARIANCE,
                Err(FilterError::NonFinite) => STATUS_FAIL_NUMERIC,
                Ok(()) if cov.is_some() => STATUS_OK,
                Ok(()) => STATUS_NO_COVARIANCE,
            };
            failed |= result.is_err();
            let d = est.diagnostics();
            let extra = est.extras();
            let branch = match extra.branch {
                Branch::None => 0.0,
                Branch::Ekf => 1.0,
                Branch::Robust => 2.0,
            };
            let mut vals = [0.0; REPLY_BASE_LEN];
            vals[0] = status;
            vals[1..5].copy_from_slice(x.as_slice());
            for i in 0..4 {
                for j in 0..4 {
                    vals[5 + 4 * i + j] = p[(i, j)];
                }
            }
            vals[21] = d.nis().unwrap_or(f64::NAN);
            vals[22] = branch;
            let mut tail = [f64::NAN; 3 + crate::estimator::MAX_MODES];
            let mut n = 0;
            if let Some(d) = extra.d_hat {
                tail[..2].copy_from_slice(d.as_slice());
                n = 2;
            }
            if let Some(m) = extra.m2_hat {
                tail[n] = m;
                n += 1;
            }
            for mu in extra.modes() {
                tail[n] = *mu;
                n += 1;
            }
            let all = vals.iter().chain(&tail[..n.min(extras.len())]);
            for (chunk, val) in reply.chunks_exact_mut(8).zip(all) {
                chunk.copy_from_slice(&val.to_le_bytes());
            }
            output.write_all(&reply).and_then(|()| output.flush()).map_err(io)?;
        }
    }
}
