//! Input checks shared by every metric: named series in, their common length or a
//! [`MetricsError`] quoting the offending value out (docs/metrics.md §1).

use super::MetricsError;

/// A named input series.
pub(crate) type Series<'a> = (&'static str, &'a [f64]);

/// Checks that the series are non-empty, at least `min` long, equally long (the first one is the
/// reference) and finite. Returns the common length.
pub(crate) fn series(min: usize, all: &[Series<'_>]) -> Result<usize, MetricsError> {
    let len = lengths(min, all)?;
    for &(name, values) in all {
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MetricsError::NonFinite { name, index, value });
        }
    }
    Ok(len)
}

/// As [`series`] without the finiteness check, for signals of which only some samples are used
/// (a swing foot's CoP is NaN while it is unloaded).
pub(crate) fn lengths(min: usize, all: &[Series<'_>]) -> Result<usize, MetricsError> {
    let Some(&(reference, first)) = all.first() else {
        return Ok(0);
    };
    let len = first.len();
    if len == 0 {
        return Err(MetricsError::Empty { name: reference });
    }
    if len < min {
        return Err(MetricsError::TooFewSamples {
            name: reference,
            len,
            min,
        });
    }
    if let Some(&(name, values)) = all.iter().find(|(_, v)| v.len() != len) {
        return Err(MetricsError::LengthMismatch {
            name,
            len: values.len(),
            reference,
            expected: len,
        });
    }
    Ok(len)
}

/// Checks a time series: as [`series`] with the others, and strictly increasing.
pub(crate) fn time_series(
    min: usize,
    time: &[f64],
    others: &[Series<'_>],
) -> Result<usize, MetricsError> {
    let mut all = vec![("time", time)];
    all.extend_from_slice(others);
    let len = series(min, &all)?;
    if let Some(index) = (1..len).find(|&k| time[k] <= time[k - 1]) {
        return Err(MetricsError::TimeNotIncreasing {
            index,
            previous: time[index - 1],
            value: time[index],
        });
    }
    Ok(len)
}

/// Checks that a scalar parameter is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, MetricsError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(MetricsError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}

/// Checks that a scalar parameter is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, MetricsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(MetricsError::InvalidParameter {
            name,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

/// Checks that the half-open sample range `start..end` is non-empty and inside `len` samples.
pub(crate) fn range(
    what: &'static str,
    start: usize,
    end: usize,
    len: usize,
) -> Result<std::ops::Range<usize>, MetricsError> {
    if start < end && end <= len {
        Ok(start..end)
    } else {
        Err(MetricsError::OutOfRange {
            what,
            start,
            end,
            len,
        })
    }
}
