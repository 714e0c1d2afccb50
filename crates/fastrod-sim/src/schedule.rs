//! Actuation schedules: actuator inputs (pressures, activations) as functions of time.

use std::path::Path;

use crate::error::SetupError;

/// A piecewise-linear signal through keyframes `(t_i, u_i)`, strictly increasing in `t`:
/// ```text
/// u(t) = u_0                                                  t ≤ t_0
/// u(t) = u_i + (u_{i+1} − u_i)·((t − t_i)/(t_{i+1} − t_i))    t_i ≤ t < t_{i+1}
/// u(t) = u_last                                               t ≥ t_last
/// ```
/// A hold is one keyframe, a ramp two, a sequence more. The ramp `(0, 0) → (1, p)` gives
/// `p·t` exactly, as COBRA's `min(p·t, p)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    times: Vec<f64>,
    values: Vec<f64>,
}

impl Signal {
    /// A constant input.
    #[must_use]
    pub fn constant(value: f64) -> Signal {
        Signal {
            times: vec![0.0],
            values: vec![value],
        }
    }

    /// A signal through keyframes `(time \[s\], value)`.
    ///
    /// # Errors
    /// If there are none, a value or time is not finite, or the times do not increase.
    pub fn new(name: &str, keyframes: &[(f64, f64)]) -> Result<Signal, SetupError> {
        if keyframes.is_empty() {
            return Err(SetupError::schedule(
                format!("`{name}`"),
                "has no keyframes; give at least one (time, value) pair",
            ));
        }
        for (i, &(t, u)) in keyframes.iter().enumerate() {
            if !t.is_finite() || !u.is_finite() {
                return Err(SetupError::schedule(
                    format!("`{name}`"),
                    format!("keyframe {i} = ({t}, {u}) is not finite (NaN or infinity)"),
                ));
            }
            if i > 0 && t <= keyframes[i - 1].0 {
                return Err(SetupError::schedule(
                    format!("`{name}`"),
                    format!(
                        "keyframe times must increase, but keyframe {i} at t = {t} s follows t = {} s; sort the keyframes by time",
                        keyframes[i - 1].0
                    ),
                ));
            }
        }
        Ok(Signal {
            times: keyframes.iter().map(|k| k.0).collect(),
            values: keyframes.iter().map(|k| k.1).collect(),
        })
    }

    /// The value at time `t` \[s\].
    #[inline]
    #[must_use]
    pub fn value(&self, t: f64) -> f64 {
        let (ts, us) = (&self.times, &self.values);
        if t <= ts[0] {
            return us[0];
        }
        let last = ts.len() - 1;
        if t >= ts[last] {
            return us[last];
        }
        // t_i ≤ t < t_{i+1}
        let i = ts.partition_point(|&x| x <= t) - 1;
        us[i] + (us[i + 1] - us[i]) * ((t - ts[i]) / (ts[i + 1] - ts[i]))
    }

    /// Smallest and largest value (the extremes of a piecewise-linear signal are keyframes).
    #[must_use]
    pub fn range(&self) -> (f64, f64) {
        let lo = self.values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self
            .values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }

    /// Time of the last keyframe \[s\].
    #[must_use]
    pub fn end_time(&self) -> f64 {
        *self.times.last().expect("a signal has keyframes")
    }
}

/// Named input signals, one per driven actuator (by the actuator's name: for the BR2 arm
/// `bend`, `twist_cw`, `twist_ccw`, in psi). Actuators without a signal get input 0.
/// Evaluated at the start of every step and held through it, as the reference does.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Schedule {
    names: Vec<String>,
    signals: Vec<Signal>,
}

impl Schedule {
    /// No inputs (every actuator at 0).
    #[must_use]
    pub fn idle() -> Schedule {
        Schedule::default()
    }

    /// A schedule from named signals.
    ///
    /// # Errors
    /// If a name appears twice.
    pub fn new(signals: Vec<(String, Signal)>) -> Result<Schedule, SetupError> {
        let mut s = Schedule::default();
        for (name, signal) in signals {
            if s.names.contains(&name) {
                return Err(SetupError::schedule(
                    format!("`{name}`"),
                    "is given twice; give each input once",
                ));
            }
            s.names.push(name);
            s.signals.push(signal);
        }
        Ok(s)
    }

    /// A schedule from keyframe lists `(name, [(time, value)…])`.
    ///
    /// # Panics
    /// If a keyframe list is invalid (see [`Signal::new`]); use [`Schedule::new`] for input
    /// from users.
    #[must_use]
    pub fn from_keyframes(inputs: &[(&str, Vec<(f64, f64)>)]) -> Schedule {
        let signals = inputs
            .iter()
            .map(|(n, k)| (n.to_string(), Signal::new(n, k).expect("valid keyframes")))
            .collect();
        Schedule::new(signals).expect("distinct names")
    }

    /// The input names.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The signal of an input, if the schedule has one.
    #[must_use]
    pub fn signal(&self, name: &str) -> Option<&Signal> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| &self.signals[i])
    }

    /// Time of the last keyframe of any signal \[s\] (0 without signals).
    #[must_use]
    pub fn end_time(&self) -> f64 {
        self.signals
            .iter()
            .map(Signal::end_time)
            .fold(0.0, f64::max)
    }

    /// Reads a table: header `time` then one column per input, one row per keyframe, values
    /// linear between rows and held after the last.
    ///
    /// # Errors
    /// A message with the line for a missing `time` column, a cell that is not a number,
    /// NaN, or times that do not increase.
    pub fn from_csv_str(text: &str, source: &str) -> Result<Schedule, SetupError> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| SetupError::schedule(source, format!("cannot read the header: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        if header.first().map(String::as_str) != Some("time") {
            return Err(SetupError::schedule(
                format!("{source} line 1"),
                format!(
                    "the first column must be `time` (then one column per actuator, e.g. `time,bend,twist_cw,twist_ccw`), got `{}`",
                    header.join(",")
                ),
            ));
        }
        if header.len() < 2 {
            return Err(SetupError::schedule(
                format!("{source} line 1"),
                "has no input columns after `time`",
            ));
        }
        let mut columns: Vec<Vec<(f64, f64)>> = vec![Vec::new(); header.len() - 1];
        for (row, record) in reader.records().enumerate() {
            let line = record
                .as_ref()
                .ok()
                .and_then(|r| r.position())
                .map_or(row + 2, |p| p.line() as usize);
            let record = record.map_err(|e| SetupError::schedule(source, format!("{e}")))?;
            if record.len() != header.len() {
                return Err(SetupError::schedule(
                    format!("{source} line {line}"),
                    format!(
                        "has {} cells but the header has {}",
                        record.len(),
                        header.len()
                    ),
                ));
            }
            let mut cells = Vec::with_capacity(record.len());
            for (c, cell) in record.iter().enumerate() {
                let v: f64 = cell.parse().map_err(|_| {
                    SetupError::schedule(
                        format!("{source} line {line}"),
                        format!("`{}` = `{cell}` is not a number", header[c]),
                    )
                })?;
                if !v.is_finite() {
                    return Err(SetupError::schedule(
                        format!("{source} line {line}"),
                        format!("`{}` = {v} is not finite; give a number", header[c]),
                    ));
                }
                cells.push(v);
            }
            let t = cells[0];
            if let Some(&(prev, _)) = columns[0].last()
                && t <= prev
            {
                return Err(SetupError::schedule(
                    format!("{source} line {line}"),
                    format!(
                        "time {t} s does not come after the previous row's {prev} s; sort the rows by time"
                    ),
                ));
            }
            for (col, &v) in columns.iter_mut().zip(&cells[1..]) {
                col.push((t, v));
            }
        }
        if columns[0].is_empty() {
            return Err(SetupError::schedule(source, "has a header but no rows"));
        }
        let signals = header[1..]
            .iter()
            .zip(&columns)
            .map(|(name, k)| Signal::new(name, k).map(|s| (name.clone(), s)))
            .collect::<Result<Vec<_>, _>>()?;
        Schedule::new(signals)
    }

    /// [`Schedule::from_csv_str`] of a file.
    ///
    /// # Errors
    /// As [`Schedule::from_csv_str`], or if the file cannot be read.
    pub fn from_csv_path(path: &Path) -> Result<Schedule, SetupError> {
        let text = std::fs::read_to_string(path).map_err(|source| SetupError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Schedule::from_csv_str(&text, &path.display().to_string())
    }

    /// For each actuator name, the index of its signal (or `None`: input 0).
    ///
    /// # Errors
    /// If a signal drives no actuator.
    pub(crate) fn bind(&self, actuators: &[String]) -> Result<Vec<Option<usize>>, SetupError> {
        for name in &self.names {
            if !actuators.contains(name) {
                return Err(SetupError::schedule(
                    format!("input `{name}`"),
                    format!(
                        "drives no actuator of this setup; its actuators are: {}",
                        if actuators.is_empty() {
                            "none".to_string()
                        } else {
                            actuators.join(", ")
                        }
                    ),
                ));
            }
        }
        Ok(actuators
            .iter()
            .map(|a| self.names.iter().position(|n| n == a))
            .collect())
    }

    /// Evaluates the bound signals at `t` into `out` (one value per actuator).
    #[inline]
    pub(crate) fn evaluate_into(&self, binding: &[Option<usize>], t: f64, out: &mut [f64]) {
        for (o, b) in out.iter_mut().zip(binding) {
            *o = b.map_or(0.0, |i| self.signals[i].value(t));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_is_exactly_cobras_min() {
        let s = Signal::new("bend", &[(0.0, 0.0), (1.0, 30.0)]).unwrap();
        for i in 0..=2000 {
            let t = i as f64 * 0.000_999_9;
            assert_eq!(s.value(t), (30.0 * t).min(30.0), "t = {t}");
        }
        let late = Signal::new("bend", &[(2.0, 0.0), (3.0, 25.0)]).unwrap();
        assert_eq!(late.value(1.0), 0.0);
        assert_eq!(late.value(2.5), 12.5);
        assert_eq!(late.value(9.0), 25.0);
        assert_eq!(Signal::constant(3.0).value(100.0), 3.0);
    }

    #[test]
    fn csv_table_interpolates_and_holds() {
        let s = Schedule::from_csv_str(
            "time,bend,twist_cw\n0,0,0\n1,30,10\n# comment\n2, 30 ,0\n",
            "test.csv",
        )
        .unwrap();
        assert_eq!(s.names(), ["bend", "twist_cw"]);
        let b = s
            .bind(&["bend".into(), "twist_cw".into(), "twist_ccw".into()])
            .unwrap();
        let mut out = [0.0; 3];
        s.evaluate_into(&b, 0.5, &mut out);
        assert_eq!(out, [15.0, 5.0, 0.0]);
        s.evaluate_into(&b, 5.0, &mut out);
        assert_eq!(out, [30.0, 0.0, 0.0]);
        assert_eq!(s.end_time(), 2.0);
    }

    #[test]
    fn bad_tables_name_line_and_fix() {
        let e = Schedule::from_csv_str("time,bend\n0,0\n2,1\n1,3\n", "s.csv").unwrap_err();
        let m = e.to_string();
        assert!(m.contains("line 4") && m.contains("sort"), "{m}");
        let m = Schedule::from_csv_str("time,bend\n0,NaN\n", "s.csv")
            .unwrap_err()
            .to_string();
        assert!(m.contains("line 2") && m.contains("not finite"), "{m}");
        let m = Schedule::from_csv_str("t,bend\n0,1\n", "s.csv")
            .unwrap_err()
            .to_string();
        assert!(m.contains("`time`"), "{m}");
        let m = Schedule::from_csv_str("time,bend\n0,abc\n", "s.csv")
            .unwrap_err()
            .to_string();
        assert!(m.contains("not a number"), "{m}");
        let s = Schedule::from_csv_str("time,bend,elbow\n0,1,2\n", "s.csv").unwrap();
        let m = s.bind(&["bend".into()]).unwrap_err().to_string();
        assert!(m.contains("elbow") && m.contains("bend"), "{m}");
    }
}
