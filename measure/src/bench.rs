//! Small helpers the benchmarks share: the median of repeated measurements, settings from the
//! environment, and the calling thread's CPU time (which, unlike wall-clock time, does not
//! count the time a loaded machine gives to other processes).

/// The median of `values` (the mean of the middle two for an even count); NaN if empty.
pub fn median(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.into_iter().collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The environment variable `key` as a number, `default` if unset or not a number.
pub fn env_or(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The argument after `name` in `args` (`--figure out.svg` gives `out.svg`), if both are there.
pub fn arg_after<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    let k = args.iter().position(|a| a == name)?;
    args.get(k + 1).map(String::as_str)
}

/// CPU time the calling thread has run, s (`CLOCK_THREAD_CPUTIME_ID`, cheap enough to read
/// per frame); NaN if the clock cannot be read.
pub fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec for the call to write.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_value_or_the_mean_of_the_middle_two() {
        assert_eq!(median([3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median([4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median([]).is_nan());
    }

    #[test]
    fn the_argument_after_a_flag_is_found_only_when_both_are_given() {
        let args: Vec<String> = ["bench", "--figure", "a.svg", "--quick"]
            .map(String::from)
            .to_vec();
        assert_eq!(arg_after(&args, "--figure"), Some("a.svg"));
        assert_eq!(arg_after(&args, "--quick"), None);
        assert_eq!(arg_after(&args, "--runs"), None);
    }

    #[test]
    fn thread_cpu_time_advances_while_the_thread_works() {
        let t0 = thread_cpu_s();
        let mut x = 0u64;
        for k in 0..5_000_000u64 {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(k));
        }
        assert!(thread_cpu_s() > t0, "{x}");
    }
}
