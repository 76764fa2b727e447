//! The one-line JSON summaries the commands print: figures rounded to the
//! places a reader needs, serialised by serde.

/// `x` rounded to `decimals` places, as a summary line prints it (NaN stays
/// NaN, which serde_json writes as `null`).
#[must_use]
pub fn rounded(x: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (x * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_to_the_places_asked_and_prints_short() {
        assert_eq!(serde_json::to_string(&rounded(0.124_83, 4)).unwrap(), "0.1248");
        assert_eq!(serde_json::to_string(&rounded(1.6504, 3)).unwrap(), "1.65");
        assert_eq!(serde_json::to_string(&rounded(f64::NAN, 3)).unwrap(), "null");
    }
}
