//! The recorder's database: one SQLite file (rusqlite, SQLite built from its bundled source).
//!
//! - **Crash safety.** The write-ahead log (`journal_mode = WAL`) with `synchronous = FULL`: a
//!   committed transaction survives the process being killed (and the machine losing power);
//!   an uncommitted one is rolled back when the file is next opened. The writer commits one
//!   transaction per batch, so a kill loses at most the frames of the batch being gathered.
//! - **Schema.** `sites` (one row per site name), `frames` (one row per track frame: its site,
//!   capture time, step, arrival time and the CBOR payload exactly as received), and
//!   `track_frames` (which track ids a frame reports, for `tracks/<id>`). Versioned by
//!   `PRAGMA user_version` ([`SCHEMA_VERSION`]) and marked as ours by `PRAGMA application_id`;
//!   a file of another version or another program is refused with an error saying so.
//! - **Retention.** [`Store::retain`] deletes the frames older than a capture-time age or
//!   beyond a count (oldest first); `auto_vacuum = INCREMENTAL` returns the freed pages to the
//!   file system, so the file stops growing.
//!
//! SQLite's integers are signed 64-bit: capture times above `i64::MAX` (the year 2262) are not
//! stored (the recorder refuses them); track ids and steps are stored bit for bit (`as i64`) and
//! read back the same way.

use crate::net::wire::TrackFrame;
use rusqlite::{Connection, OpenFlags, OptionalExtension, params};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The schema version this recorder writes and reads (`PRAGMA user_version`).
pub const SCHEMA_VERSION: i64 = 1;

/// `PRAGMA application_id` of a recorder database: "EGMT".
pub const APPLICATION_ID: i64 = 0x4547_4d54;

/// How long a connection waits for another's lock before it gives up.
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// The write-ahead log is truncated to this size after a checkpoint.
const JOURNAL_SIZE_LIMIT: i64 = 8 << 20;

const SCHEMA: &str = "
CREATE TABLE sites (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE
);
CREATE TABLE frames (
    id INTEGER PRIMARY KEY,
    site INTEGER NOT NULL REFERENCES sites(id),
    capture_ns INTEGER NOT NULL,
    step INTEGER NOT NULL,
    received_ns INTEGER NOT NULL,
    payload BLOB NOT NULL
);
CREATE INDEX frames_by_site_time ON frames(site, capture_ns);
CREATE INDEX frames_by_time ON frames(capture_ns);
CREATE TABLE track_frames (
    track INTEGER NOT NULL,
    frame INTEGER NOT NULL,
    PRIMARY KEY (track, frame)
) WITHOUT ROWID;
CREATE INDEX track_frames_by_frame ON track_frames(frame);
";

/// What can go wrong with the database file.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{}: {source}", path.display())]
    Sqlite {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    #[error(
        "{}: recorder schema version {found}, this recorder reads version {SCHEMA_VERSION}: \
         use a new file (or the recorder that wrote it)", path.display()
    )]
    Version { path: PathBuf, found: i64 },
    #[error("{}: not a recorder database (application_id {found:#x})", path.display())]
    Foreign { path: PathBuf, found: i64 },
}

type Result<T> = std::result::Result<T, StoreError>;

/// Attaches the file's path to a SQLite error.
trait At<T> {
    fn at(self, path: &Path) -> Result<T>;
}

impl<T> At<T> for rusqlite::Result<T> {
    fn at(self, path: &Path) -> Result<T> {
        self.map_err(|source| StoreError::Sqlite {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// A track frame to store: its indexed fields and its payload as received.
#[derive(Debug, Clone, PartialEq)]
pub struct NewFrame {
    pub site: String,
    pub capture_ns: u64,
    pub step: u64,
    /// Arrival time at the recorder, ns since the epoch (its own clock).
    pub received_ns: u64,
    /// The ids of the frame's tracks (not of its late reports).
    pub track_ids: Vec<u64>,
    pub payload: Vec<u8>,
}

impl NewFrame {
    /// A decoded frame and the bytes it was decoded from.
    pub fn new(f: &TrackFrame, payload: Vec<u8>, received_ns: u64) -> Self {
        Self {
            site: f.site.clone(),
            capture_ns: f.capture_ns,
            step: f.step,
            received_ns,
            track_ids: f.tracks.iter().map(|t| t.id).collect(),
            payload,
        }
    }
}

/// A capture-time window, both ends included.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub since: u64,
    pub until: u64,
}

impl Window {
    pub const ALL: Window = Window {
        since: 0,
        until: u64::MAX,
    };

    /// The window of a query's `since`/`until` (an end not given is open).
    pub fn of(q: &crate::net::query::TrackQuery) -> Window {
        Window {
            since: q.since.unwrap_or(0),
            until: q.until.unwrap_or(u64::MAX),
        }
    }

    /// The window's ends as SQLite integers (clamped to `i64::MAX`).
    fn bounds(self) -> (i64, i64) {
        let c = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        (c(self.since), c(self.until))
    }
}

/// This host's clock, ns since the Unix epoch, as a capture time is stored.
fn now_ns() -> i64 {
    i64::try_from(crate::net::clock::wall_ns()).unwrap_or(i64::MAX)
}

/// What the retention keeps: frames whose capture time is within `max_age_ns` of the newest
/// stored one, and at most `max_frames` frames (the newest). `None`: no such limit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Retention {
    pub max_age_ns: Option<u64>,
    pub max_frames: Option<u64>,
}

/// The database's contents in numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Frames by site (sites with none left out).
    pub frames: BTreeMap<String, u64>,
    /// Capture times of the oldest and the newest frame, `None` when empty.
    pub oldest_ns: Option<u64>,
    pub newest_ns: Option<u64>,
}

/// One connection to a recorder database: the writer's, or a reader's.
pub struct Store {
    conn: Connection,
    path: PathBuf,
    /// Frames in the database (the writer keeps it up to date).
    frames: u64,
    /// Site name → row id, of the sites known to be in the database.
    sites: HashMap<String, i64>,
}

impl Store {
    /// Opens the file for writing, creating it with the current schema when it is new or
    /// empty; an existing file must be a recorder database of [`SCHEMA_VERSION`].
    pub fn open(path: &Path) -> Result<Store> {
        let conn = Connection::open(path).at(path)?;
        conn.busy_timeout(BUSY_TIMEOUT).at(path)?;
        // auto_vacuum must be set before the first table; WAL is then a property of the file.
        let blank = is_blank(&conn).at(path)?;
        if blank {
            conn.pragma_update(None, "auto_vacuum", "INCREMENTAL")
                .at(path)?;
        }
        let _mode: String = conn
            .pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get(0))
            .at(path)?;
        conn.pragma_update(None, "synchronous", "FULL").at(path)?;
        conn.pragma_update(None, "journal_size_limit", JOURNAL_SIZE_LIMIT)
            .at(path)?;
        if blank {
            create_schema(&conn).at(path)?;
        }
        check_schema(&conn, path)?;
        Store::with_counts(conn, path)
    }

    /// Opens an existing recorder database read-only (queries, export, checks).
    pub fn open_read(path: &Path) -> Result<Store> {
        let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let conn = Connection::open_with_flags(path, flags).at(path)?;
        conn.busy_timeout(BUSY_TIMEOUT).at(path)?;
        check_schema(&conn, path)?;
        Store::with_counts(conn, path)
    }

    fn with_counts(conn: Connection, path: &Path) -> Result<Store> {
        let frames: i64 = conn
            .query_row("SELECT COUNT(*) FROM frames", [], |r| r.get(0))
            .at(path)?;
        let mut s = Store {
            conn,
            path: path.to_path_buf(),
            frames: u64::try_from(frames).unwrap_or(0),
            sites: HashMap::new(),
        };
        s.sites = s.site_ids()?;
        Ok(s)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames in the database, as the writer counts them.
    pub fn len(&self) -> u64 {
        self.frames
    }

    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    fn site_ids(&self) -> Result<HashMap<String, i64>> {
        let mut st = self
            .conn
            .prepare_cached("SELECT name, id FROM sites")
            .at(&self.path)?;
        let rows = st
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .at(&self.path)?;
        rows.collect::<rusqlite::Result<_>>().at(&self.path)
    }

    /// Stores a batch of frames in one transaction: all of them or, on an error, none.
    pub fn insert(&mut self, batch: &[NewFrame]) -> Result<()> {
        let path = self.path.clone();
        let tx = self.conn.transaction().at(&path)?;
        let mut new_sites = HashMap::new();
        {
            let mut site_st = tx
                .prepare_cached("INSERT INTO sites(name) VALUES (?1) RETURNING id")
                .at(&path)?;
            let mut frame_st = tx
                .prepare_cached(
                    "INSERT INTO frames(site, capture_ns, step, received_ns, payload) \
                     VALUES (?1, ?2, ?3, ?4, ?5)",
                )
                .at(&path)?;
            let mut track_st = tx
                .prepare_cached("INSERT OR IGNORE INTO track_frames(track, frame) VALUES (?1, ?2)")
                .at(&path)?;
            for f in batch {
                let site = match self.sites.get(&f.site).or(new_sites.get(&f.site)) {
                    Some(id) => *id,
                    None => {
                        let id: i64 = site_st.query_row([&f.site], |r| r.get(0)).at(&path)?;
                        new_sites.insert(f.site.clone(), id);
                        id
                    }
                };
                let capture = i64::try_from(f.capture_ns).unwrap_or(i64::MAX);
                let received = i64::try_from(f.received_ns).unwrap_or(i64::MAX);
                frame_st
                    .execute(params![site, capture, f.step as i64, received, f.payload])
                    .at(&path)?;
                let frame = tx.last_insert_rowid();
                for id in &f.track_ids {
                    track_st.execute(params![*id as i64, frame]).at(&path)?;
                }
            }
        }
        tx.commit().at(&path)?;
        self.sites.extend(new_sites);
        self.frames += batch.len() as u64;
        Ok(())
    }

    /// Applies the retention: deletes the frames it does not keep (and their track rows), then
    /// gives the free pages back to the file system once they are a quarter of the file.
    /// Returns how many frames were deleted.
    pub fn retain(&mut self, r: &Retention) -> Result<u64> {
        let path = self.path.clone();
        let tx = self.conn.transaction().at(&path)?;
        let mut deleted = 0;
        if let Some(age) = r.max_age_ns {
            let newest: Option<i64> = tx
                .query_row("SELECT MAX(capture_ns) FROM frames", [], |r| r.get(0))
                .at(&path)?;
            if let Some(newest) = newest {
                // Not beyond this host's clock: one frame stamped far ahead does not make
                // every other frame old.
                let newest = newest.min(now_ns());
                let cutoff = newest.saturating_sub(i64::try_from(age).unwrap_or(i64::MAX));
                tx.execute(
                    "DELETE FROM track_frames WHERE frame IN \
                     (SELECT id FROM frames WHERE capture_ns < ?1)",
                    [cutoff],
                )
                .at(&path)?;
                deleted += tx
                    .execute("DELETE FROM frames WHERE capture_ns < ?1", [cutoff])
                    .at(&path)? as u64;
            }
        }
        let left = self.frames.saturating_sub(deleted);
        if let Some(max) = r.max_frames.filter(|m| left > *m) {
            let excess = i64::try_from(left - max).unwrap_or(i64::MAX);
            let oldest = "SELECT id FROM frames ORDER BY capture_ns, id LIMIT ?1";
            tx.execute(
                &format!("DELETE FROM track_frames WHERE frame IN ({oldest})"),
                [excess],
            )
            .at(&path)?;
            deleted += tx
                .execute(
                    &format!("DELETE FROM frames WHERE id IN ({oldest})"),
                    [excess],
                )
                .at(&path)? as u64;
        }
        tx.commit().at(&path)?;
        self.frames = self.frames.saturating_sub(deleted);
        if deleted > 0 {
            self.vacuum_if_sparse()?;
        }
        Ok(deleted)
    }

    /// `PRAGMA incremental_vacuum` when the free pages are over a quarter of the file (and
    /// over 64 pages): the file shrinks instead of keeping its largest size.
    fn vacuum_if_sparse(&self) -> Result<()> {
        let page = |name: &str| {
            self.conn
                .pragma_query_value(None, name, |r| r.get::<_, i64>(0))
                .at(&self.path)
        };
        let (free, pages) = (page("freelist_count")?, page("page_count")?);
        if free > 64 && free * 4 > pages {
            // The pragma frees one page per step: step it to the end. The file shrinks when
            // the log is checkpointed (now, unless a reader holds it: then at a later one).
            self.conn
                .pragma_query(None, "incremental_vacuum", |_| Ok(()))
                .at(&self.path)?;
            self.conn
                .pragma_query(None, "wal_checkpoint", |_| Ok(()))
                .at(&self.path)?;
        }
        Ok(())
    }

    /// The names of the sites that have frames.
    pub fn sites(&self) -> Result<Vec<String>> {
        let mut st = self
            .conn
            .prepare_cached(
                "SELECT name FROM sites s WHERE EXISTS \
                 (SELECT 1 FROM frames f WHERE f.site = s.id) ORDER BY name",
            )
            .at(&self.path)?;
        let rows = st.query_map([], |r| r.get(0)).at(&self.path)?;
        rows.collect::<rusqlite::Result<_>>().at(&self.path)
    }

    /// How many frames of `site` the window holds.
    pub fn count(&self, site: &str, w: Window) -> Result<u64> {
        let (since, until) = w.bounds();
        let n: i64 = self
            .conn
            .prepare_cached(
                "SELECT COUNT(*) FROM frames f JOIN sites s ON s.id = f.site \
                 WHERE s.name = ?1 AND f.capture_ns BETWEEN ?2 AND ?3",
            )
            .at(&self.path)?
            .query_row(params![site, since, until], |r| r.get(0))
            .at(&self.path)?;
        Ok(u64::try_from(n).unwrap_or(0))
    }

    /// Calls `each` with the payload of every frame of `site` in the window, oldest first
    /// (by capture time, then arrival), until it returns `false`.
    pub fn each_frame(
        &self,
        site: &str,
        w: Window,
        mut each: impl FnMut(Vec<u8>) -> bool,
    ) -> Result<()> {
        let (since, until) = w.bounds();
        let mut st = self
            .conn
            .prepare_cached(
                "SELECT f.payload FROM frames f JOIN sites s ON s.id = f.site \
                 WHERE s.name = ?1 AND f.capture_ns BETWEEN ?2 AND ?3 \
                 ORDER BY f.capture_ns, f.id",
            )
            .at(&self.path)?;
        let mut rows = st.query(params![site, since, until]).at(&self.path)?;
        while let Some(row) = rows.next().at(&self.path)? {
            if !each(row.get(0).at(&self.path)?) {
                break;
            }
        }
        Ok(())
    }

    /// The payload of the newest frame of `site` (by capture time, then arrival).
    pub fn latest(&self, site: &str) -> Result<Option<Vec<u8>>> {
        self.conn
            .prepare_cached(
                "SELECT f.payload FROM frames f JOIN sites s ON s.id = f.site \
                 WHERE s.name = ?1 ORDER BY f.capture_ns DESC, f.id DESC LIMIT 1",
            )
            .at(&self.path)?
            .query_row([site], |r| r.get(0))
            .optional()
            .at(&self.path)
    }

    /// The payloads of the frames of `site` in the window that report track `id`, oldest
    /// first; at most `limit` (the count is returned when there are more, and no payload).
    pub fn track_frames(
        &self,
        site: &str,
        id: u64,
        w: Window,
        limit: u64,
    ) -> Result<std::result::Result<Vec<Vec<u8>>, u64>> {
        let (since, until) = w.bounds();
        // CROSS JOIN: SQLite keeps the track's rows as the outer loop (its primary key),
        // instead of scanning the site's frames in the window for the track.
        let from = "FROM track_frames t CROSS JOIN frames f ON f.id = t.frame \
                    WHERE t.track = ?1 AND f.site = (SELECT id FROM sites WHERE name = ?2) \
                    AND f.capture_ns BETWEEN ?3 AND ?4";
        let args = params![id as i64, site, since, until];
        let n: i64 = (self.conn.prepare_cached(&format!("SELECT COUNT(*) {from}")))
            .at(&self.path)?
            .query_row(args, |r| r.get(0))
            .at(&self.path)?;
        let n = u64::try_from(n).unwrap_or(0);
        if n > limit {
            return Ok(Err(n));
        }
        let sql = format!("SELECT f.payload {from} ORDER BY f.capture_ns, f.id");
        let mut st = self.conn.prepare_cached(&sql).at(&self.path)?;
        let rows = st.query_map(args, |r| r.get(0)).at(&self.path)?;
        Ok(Ok(rows.collect::<rusqlite::Result<_>>().at(&self.path)?))
    }

    /// Frames by site and the oldest and newest capture time.
    pub fn stats(&self) -> Result<Stats> {
        let mut st = self
            .conn
            .prepare_cached(
                "SELECT s.name, COUNT(*), MIN(f.capture_ns), MAX(f.capture_ns) \
                 FROM frames f JOIN sites s ON s.id = f.site GROUP BY s.name",
            )
            .at(&self.path)?;
        let rows = st
            .query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, i64>(2)?,
                    r.get::<_, i64>(3)?,
                ))
            })
            .at(&self.path)?;
        let mut s = Stats::default();
        for row in rows {
            let (site, n, lo, hi) = row.at(&self.path)?;
            let (lo, hi) = (lo.max(0) as u64, hi.max(0) as u64);
            s.frames.insert(site, n.max(0) as u64);
            s.oldest_ns = Some(s.oldest_ns.map_or(lo, |o| o.min(lo)));
            s.newest_ns = Some(s.newest_ns.map_or(hi, |o| o.max(hi)));
        }
        Ok(s)
    }

    /// Bytes on disk: the database file and its write-ahead log.
    pub fn file_bytes(&self) -> u64 {
        let (db, wal) = self.file_sizes();
        db + wal
    }

    /// Bytes of the database file, and of its write-ahead log.
    pub fn file_sizes(&self) -> (u64, u64) {
        let size = |p: PathBuf| std::fs::metadata(p).map_or(0, |m| m.len());
        let mut wal = self.path.clone().into_os_string();
        wal.push("-wal");
        (size(self.path.clone()), size(PathBuf::from(wal)))
    }

    /// `PRAGMA integrity_check`: `"ok"`, or SQLite's list of problems.
    pub fn integrity_check(&self) -> Result<String> {
        let mut lines = Vec::new();
        self.conn
            .pragma_query(None, "integrity_check", |r| {
                lines.push(r.get::<_, String>(0)?);
                Ok(())
            })
            .at(&self.path)?;
        Ok(lines.join("\n"))
    }
}

/// Whether the file has no schema yet (new, or created empty).
fn is_blank(conn: &Connection) -> rusqlite::Result<bool> {
    let tables: i64 = conn.query_row("SELECT COUNT(*) FROM sqlite_schema", [], |r| r.get(0))?;
    let version: i64 = conn.pragma_query_value(None, "user_version", |r| r.get(0))?;
    Ok(tables == 0 && version == 0)
}

/// Creates the tables in one transaction and marks the file as a recorder database.
fn create_schema(conn: &Connection) -> rusqlite::Result<()> {
    conn.execute_batch(&format!(
        "BEGIN; {SCHEMA} PRAGMA application_id = {APPLICATION_ID}; \
         PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;"
    ))
}

/// Refuses a file that is not a recorder database of [`SCHEMA_VERSION`].
fn check_schema(conn: &Connection, path: &Path) -> Result<()> {
    let app: i64 = conn
        .pragma_query_value(None, "application_id", |r| r.get(0))
        .at(path)?;
    if app != APPLICATION_ID {
        return Err(StoreError::Foreign {
            path: path.to_path_buf(),
            found: app,
        });
    }
    let version: i64 = conn
        .pragma_query_value(None, "user_version", |r| r.get(0))
        .at(path)?;
    if version != SCHEMA_VERSION {
        return Err(StoreError::Version {
            path: path.to_path_buf(),
            found: version,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_db(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("eagermot-store-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("r.sqlite")
    }

    fn row(site: &str, capture_ns: u64, tracks: &[u64]) -> NewFrame {
        NewFrame {
            site: site.into(),
            capture_ns,
            step: capture_ns,
            received_ns: 7,
            track_ids: tracks.to_vec(),
            payload: capture_ns.to_le_bytes().repeat(256),
        }
    }

    fn captures(s: &Store, site: &str) -> Vec<u64> {
        let mut v = Vec::new();
        s.each_frame(site, Window::ALL, |p| {
            v.push(u64::from_le_bytes(p[..8].try_into().unwrap()));
            true
        })
        .unwrap();
        v
    }

    #[test]
    fn a_new_file_gets_the_schema_and_is_opened_again() {
        let db = temp_db("schema");
        {
            let mut s = Store::open(&db).unwrap();
            s.insert(&[row("a", 5, &[1, 2]), row("b", 3, &[1]), row("a", 4, &[2])])
                .unwrap();
        }
        let s = Store::open(&db).unwrap();
        let pragma = |n: &str| {
            s.conn
                .pragma_query_value(None, n, |r| r.get::<_, rusqlite::types::Value>(0))
                .unwrap()
        };
        use rusqlite::types::Value;
        assert_eq!(pragma("journal_mode"), Value::Text("wal".into()));
        assert_eq!(pragma("auto_vacuum"), Value::Integer(2), "incremental");
        assert_eq!(pragma("synchronous"), Value::Integer(2), "full");
        assert_eq!(pragma("user_version"), Value::Integer(SCHEMA_VERSION));
        assert_eq!(s.len(), 3);
        assert_eq!(captures(&s, "a"), vec![4, 5], "oldest first");
        assert_eq!(s.sites().unwrap(), vec!["a", "b"]);
        let stats = s.stats().unwrap();
        assert_eq!((stats.oldest_ns, stats.newest_ns), (Some(3), Some(5)));
        assert_eq!(stats.frames.get("a"), Some(&2));
        let w = Window { since: 5, until: 5 };
        assert_eq!(s.count("a", w).unwrap(), 1);
        let two = s.track_frames("a", 2, Window::ALL, 10).unwrap().unwrap();
        assert_eq!(two.len(), 2);
        assert_eq!(s.track_frames("a", 2, Window::ALL, 1).unwrap(), Err(2));
        assert_eq!(s.integrity_check().unwrap(), "ok");
        let r = Store::open_read(&db).unwrap();
        assert_eq!(r.latest("a").unwrap(), Some(row("a", 5, &[]).payload));
    }

    #[test]
    fn a_file_of_another_version_or_program_is_refused() {
        let db = temp_db("version");
        drop(Store::open(&db).unwrap());
        Connection::open(&db)
            .unwrap()
            .pragma_update(None, "user_version", 2)
            .unwrap();
        let e = Store::open(&db).err().expect("refused");
        assert!(matches!(e, StoreError::Version { found: 2, .. }), "{e}");
        assert!(e.to_string().contains("schema version 2"), "{e}");
        assert!(Store::open_read(&db).is_err());

        let other = temp_db("foreign");
        let c = Connection::open(&other).unwrap();
        c.execute_batch("CREATE TABLE t(x)").unwrap();
        drop(c);
        let e = Store::open(&other).err().expect("refused");
        assert!(matches!(e, StoreError::Foreign { found: 0, .. }), "{e}");

        let text = temp_db("text");
        std::fs::write(&text, "not a database at all, not at all........................................................................").unwrap();
        let e = Store::open(&text).err().expect("refused");
        assert!(matches!(e, StoreError::Sqlite { .. }), "{e}");
        assert!(e.to_string().contains("r.sqlite"), "names the file: {e}");
    }

    #[test]
    fn retention_keeps_an_age_and_a_count() {
        let db = temp_db("retention");
        let mut s = Store::open(&db).unwrap();
        s.insert(&(0..10).map(|t| row("a", t * 10, &[t])).collect::<Vec<_>>())
            .unwrap();
        let by_age = Retention {
            max_age_ns: Some(35),
            max_frames: None,
        };
        assert_eq!(s.retain(&by_age).unwrap(), 6);
        assert_eq!(
            captures(&s, "a"),
            vec![60, 70, 80, 90],
            "within 35 ns of 90"
        );
        let by_count = Retention {
            max_age_ns: None,
            max_frames: Some(3),
        };
        assert_eq!(s.retain(&by_count).unwrap(), 1);
        assert_eq!(captures(&s, "a"), vec![70, 80, 90], "the newest 3");
        assert_eq!(s.len(), 3);
        assert!(
            s.track_frames("a", 6, Window::ALL, 9)
                .unwrap()
                .unwrap()
                .is_empty()
        );
        let tracks: i64 = s
            .conn
            .query_row("SELECT COUNT(*) FROM track_frames", [], |r| r.get(0))
            .unwrap();
        assert_eq!(tracks, 3, "track rows go with their frames");
        assert_eq!(s.retain(&Retention::default()).unwrap(), 0);
    }

    #[test]
    fn a_frame_stamped_far_ahead_does_not_age_the_others() {
        let db = temp_db("retention-future");
        let mut s = Store::open(&db).unwrap();
        let now = now_ns() as u64;
        let day = 86_400_000_000_000;
        let rows = [
            row("a", now - 2 * day, &[1]),
            row("a", now - 1_000_000_000, &[2]),
            row("a", now + 10 * day, &[3]),
        ];
        s.insert(&rows).unwrap();
        let hour = Retention {
            max_age_ns: Some(3_600_000_000_000),
            max_frames: None,
        };
        assert_eq!(
            s.retain(&hour).unwrap(),
            1,
            "only the two-day-old frame goes"
        );
        assert_eq!(captures(&s, "a"), vec![now - 1_000_000_000, now + 10 * day]);
    }

    /// With a retention, the file stops growing: pages freed by the deletes are reused or
    /// given back.
    #[test]
    fn the_file_stops_growing_under_retention() {
        let db = temp_db("growth");
        let mut s = Store::open(&db).unwrap();
        let r = Retention {
            max_age_ns: None,
            max_frames: Some(500),
        };
        let pages = |s: &Store| -> i64 {
            s.conn
                .pragma_query_value(None, "page_count", |r| r.get(0))
                .unwrap()
        };
        let mut sizes = Vec::new();
        for round in 0..12u64 {
            let batch: Vec<_> = (0..250)
                .map(|i| row("a", round * 1000 + i, &[round * 1000 + i, 1]))
                .collect();
            s.insert(&batch).unwrap();
            s.retain(&r).unwrap();
            sizes.push(pages(&s));
        }
        assert_eq!(s.len(), 500);
        let (early, late) = (sizes[3], sizes[11]);
        assert!(late <= early + early / 10, "pages per round: {sizes:?}");
        // A smaller retention gives pages back.
        s.retain(&Retention {
            max_age_ns: None,
            max_frames: Some(50),
        })
        .unwrap();
        assert!(
            pages(&s) < late / 2,
            "{} pages after, {late} before",
            pages(&s)
        );
        assert_eq!(s.integrity_check().unwrap(), "ok");
    }
}
