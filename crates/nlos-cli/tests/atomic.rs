//! The process-wide output transaction of `nlos_cli::io::atomic`, in a test binary of its own (a
//! transaction stages every write of the process, so it must not share one with other tests).

mod common;

use std::fs;

use nlos_cli::io::atomic::{Transaction, write_atomic};

use common::TempDir;

#[test]
fn transaction_is_all_or_nothing() {
    let dir = TempDir::new("atomic-tx");
    let d = &dir.0;
    let (a, b) = (d.join("a.txt"), d.join("b.txt"));
    fs::write(&a, b"old a").unwrap();
    fs::write(&b, b"old b").unwrap();
    {
        let _tx = Transaction::begin().unwrap();
        write_atomic(&a, b"new a").unwrap();
        write_atomic(&b, b"new b").unwrap();
        // Nothing replaced before the commit; dropped here without one.
        assert_eq!(fs::read(&a).unwrap(), b"old a");
    }
    assert_eq!(fs::read(&a).unwrap(), b"old a");
    assert_eq!(fs::read(&b).unwrap(), b"old b");
    let tx = Transaction::begin().unwrap();
    write_atomic(&a, b"new a").unwrap();
    write_atomic(&b, b"new b").unwrap();
    assert_eq!(tx.staged(), vec![a.clone(), b.clone()]);
    tx.commit().unwrap();
    assert_eq!(fs::read(&a).unwrap(), b"new a");
    assert_eq!(fs::read(&b).unwrap(), b"new b");
    let left: Vec<_> = fs::read_dir(d).unwrap().collect();
    assert_eq!(left.len(), 2, "temporaries left behind: {left:?}");
}
