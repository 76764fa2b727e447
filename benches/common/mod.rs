//! What the benchmarks share: the closing table of medians, read from the
//! estimates criterion stores, so each run prints its figures side by side
//! with the baseline measured in the same invocation.

/// Reads the median point estimate (ns) criterion stored for one benchmark.
fn median_ns(group: &str, name: &str) -> Option<f64> {
    let target = std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| "target".to_owned());
    let path = format!("{target}/criterion/{group}/{name}/new/estimates.json");
    let json = std::fs::read_to_string(path).ok()?;
    let after = &json[json.find("\"median\"")?..];
    let after = &after[after.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    let end = after.find([',', '}'])?;
    after[..end].trim().parse().ok()
}

/// Prints the median of each named benchmark of each group.
pub fn print_medians(groups: &[(&str, &[&str])]) {
    for (group, names) in groups {
        println!("\nmedians ({group}):");
        for name in *names {
            match median_ns(group, name) {
                Some(ns) if ns >= 1e6 => println!("  {name:<40} {:>10.3} ms", ns / 1e6),
                Some(ns) if ns >= 1e3 => println!("  {name:<40} {:>10.3} µs", ns / 1e3),
                Some(ns) => println!("  {name:<40} {ns:>10.1} ns"),
                None => println!("  {name:<40} (not run)"),
            }
        }
    }
}
