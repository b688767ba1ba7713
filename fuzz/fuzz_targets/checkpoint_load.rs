//! `aces_load` of arbitrary bytes, resealed (a fresh CRC-32, so the payload's
//! parser is reached) when the first byte is odd. A refused checkpoint
//! leaves the optimiser as it was, except a resealed one that passes every
//! check and does not rebuild: that one leaves it empty, never half-loaded.
//! An accepted one saves back to the same bytes and keeps working.
#![no_main]

use std::sync::OnceLock;

use aces_ffi::aces_status::*;
use aces_fuzz::{Opt, reseal, small_config};
use libfuzzer_sys::fuzz_target;

/// ACES (every part of the state in use) after three trials, one failed.
fn config() -> aces_ffi::aces_config {
    small_config(3)
}

fn before() -> &'static [u8] {
    static BEFORE: OnceLock<Vec<u8>> = OnceLock::new();
    BEFORE.get_or_init(|| {
        let mut o = Opt::new(&config()).unwrap();
        assert_eq!(o.tell(&[0.5], &[0.2, 0.7], 1.0), ACES_OK);
        assert_eq!(o.tell(&[0.1], &[0.9, 0.3], -0.5), ACES_OK);
        assert_eq!(o.tell_failure(&[0.8], &[0.4, 0.4]), ACES_OK);
        o.save()
    })
}

fn empty() -> &'static [u8] {
    static EMPTY: OnceLock<Vec<u8>> = OnceLock::new();
    EMPTY.get_or_init(|| Opt::new(&config()).unwrap().save())
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if mode & 1 == 1 {
        reseal(&mut bytes);
    }
    let mut o = Opt::new(&config()).unwrap();
    assert_eq!(o.load(before()), ACES_OK);
    let status = o.load(&bytes);
    let after = o.save();
    if status != ACES_OK {
        assert_ne!(status, ACES_ERR_PANIC);
        if after != before() {
            // Only the rebuild that failed after every check empties it.
            assert_eq!(status, ACES_ERR_CHECKPOINT_CORRUPT);
            assert_eq!(after, empty());
        }
        return;
    }
    assert_eq!(after[..], bytes[..after.len()], "load then save differs");
    // The loaded state works: a selection in the boxes, then a tell.
    let (mut s, mut t) = ([0.0; 1], [0.0; 2]);
    let status = o.select(&mut s, &mut t);
    if status == ACES_OK {
        o.assert_in_boxes(&s, &t);
        let told = o.tell(&s, &t, 0.25);
        assert!(matches!(
            told,
            ACES_OK | ACES_ERR_REWARD_RANGE | ACES_ERR_NUMERICAL_FAILURE
        ));
    } else {
        assert!(matches!(
            status,
            ACES_ERR_CAPACITY_EXHAUSTED
                | ACES_ERR_NUMERICAL_FAILURE
                | ACES_ERR_NOT_POSITIVE_DEFINITE
        ));
        assert_eq!(o.save(), after, "a failed select changed the state");
    }
});
