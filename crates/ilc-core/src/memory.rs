//! How much memory a piece of work may take, decided before it allocates: a request past what
//! the machine can give is refused with its size and an alternative, never left to abort the
//! process (an allocation failure is not an error Rust can return from a matrix constructor).

/// Memory the system says it can still give (Linux `MemAvailable`), bytes; `None` elsewhere.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// Refuses `bytes` for `what` when it exceeds half the available memory (the rest is the
/// process's other work and the system's), or when the allocator cannot reserve it now (an
/// address-space limit such as `ulimit -v`). `alternative` says what to do instead.
pub fn check(what: &str, bytes: u128, alternative: &str) -> Result<(), String> {
    let gib = |b: u128| b as f64 / (1u64 << 30) as f64;
    let refuse = |limit: String| {
        Err(format!(
            "{what} needs ≈ {:.2} GiB, more than {limit}; {alternative}",
            gib(bytes)
        ))
    };
    if let Some(avail) = available_bytes()
        && bytes > u128::from(avail / 2)
    {
        return refuse(format!(
            "half the memory available now ({:.2} GiB)",
            gib(u128::from(avail / 2))
        ));
    }
    // The reservation is probed and dropped: with overcommit it costs no pages, and under an
    // address-space limit it fails here instead of inside the work.
    let Ok(n) = usize::try_from(bytes) else {
        return refuse("this machine can address".into());
    };
    let mut probe: Vec<u8> = Vec::new();
    if probe.try_reserve_exact(n).is_err() {
        return refuse("the allocator can reserve now".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_impossible_request_is_refused_with_its_size_and_the_alternative() {
        let e = super::check("the test", 1u128 << 70, "use less").unwrap_err();
        assert!(
            e.contains("the test needs ≈ ") && e.contains("GiB") && e.ends_with("; use less"),
            "{e}"
        );
        assert!(super::check("a little", 1024, "-").is_ok());
    }
}
