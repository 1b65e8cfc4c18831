//! The runner's file helpers, one copy each: atomic writes and copies (a reader, or `--resume` after a
//! crash, sees either the old file or the whole new one, never a torn half) and the recognition and
//! removal of a killed write's temporary files, all from the workspace's `atomic-files` crate (which the
//! libraries write their own files with too), and CSV tables from row structs (`robobo-report`'s).

pub(crate) use atomic_files::is_temporary;
pub use atomic_files::{
    FileError, copy as copy_atomic, create_dir, remove_temporaries, write as write_atomic,
};
pub use robobo_report::csv_bytes;
