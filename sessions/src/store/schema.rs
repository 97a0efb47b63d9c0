//! Versioned schema migrations. `PRAGMA user_version` holds the version; each migration runs in
//! the same transaction as the version bump, so a store is always at one version.

/// `PRAGMA application_id` of a sadp store ("SADP").
pub(crate) const APPLICATION_ID: i64 = 0x5341_4450;

/// Migration `i` brings the store from version `i` to `i + 1`.
pub(crate) const MIGRATIONS: &[&str] = &[
    // 1: episodes, label revisions, review history, retraining queue, exports, policy bundles.
    r#"
    CREATE TABLE episodes (
        id            INTEGER PRIMARY KEY,
        path          TEXT NOT NULL UNIQUE,
        sha256        TEXT NOT NULL,
        meta_json     TEXT NOT NULL,
        instruction   TEXT NOT NULL,
        n_frames      INTEGER NOT NULL CHECK (n_frames >= 0),
        status        TEXT NOT NULL CHECK (status IN ('recorded', 'interrupted')),
        review        TEXT NOT NULL DEFAULT 'unreviewed'
                      CHECK (review IN ('unreviewed', 'accepted', 'rejected')),
        registered_at TEXT NOT NULL
    );
    CREATE TABLE label_revisions (
        id            INTEGER PRIMARY KEY,
        episode_id    INTEGER NOT NULL REFERENCES episodes(id),
        revision      INTEGER NOT NULL CHECK (revision >= 1),
        labels_json   TEXT NOT NULL,
        author        TEXT NOT NULL,
        reason        TEXT NOT NULL,
        created_at    TEXT NOT NULL,
        restored_from INTEGER REFERENCES label_revisions(id),
        UNIQUE (episode_id, revision)
    );
    CREATE TABLE review_history (
        id         INTEGER PRIMARY KEY,
        episode_id INTEGER NOT NULL REFERENCES episodes(id),
        state      TEXT NOT NULL CHECK (state IN ('unreviewed', 'accepted', 'rejected')),
        author     TEXT NOT NULL,
        note       TEXT NOT NULL,
        at         TEXT NOT NULL
    );
    CREATE TABLE bundles (
        id              TEXT PRIMARY KEY,
        path            TEXT NOT NULL,
        sha256          TEXT NOT NULL,
        provenance_json TEXT NOT NULL,
        deployed        INTEGER NOT NULL DEFAULT 0 CHECK (deployed IN (0, 1)),
        registered_at   TEXT NOT NULL
    );
    CREATE TABLE exports (
        id             INTEGER PRIMARY KEY,
        dir            TEXT NOT NULL,
        dataset_sha256 TEXT NOT NULL,
        encoder_id     TEXT NOT NULL,
        n_episodes     INTEGER NOT NULL,
        n_frames       INTEGER NOT NULL,
        created_at     TEXT NOT NULL
    );
    CREATE TABLE queue (
        id         INTEGER PRIMARY KEY,
        episode_id INTEGER NOT NULL REFERENCES episodes(id),
        state      TEXT NOT NULL CHECK (state IN
                   ('queued', 'exported', 'training', 'trained', 'deployed', 'failed')),
        reason     TEXT,
        export_id  INTEGER REFERENCES exports(id),
        bundle_id  TEXT REFERENCES bundles(id),
        created_at TEXT NOT NULL,
        updated_at TEXT NOT NULL
    );
    CREATE TABLE queue_history (
        id         INTEGER PRIMARY KEY,
        entry_id   INTEGER NOT NULL REFERENCES queue(id),
        from_state TEXT,
        to_state   TEXT NOT NULL,
        reason     TEXT,
        at         TEXT NOT NULL
    );
    CREATE INDEX label_revisions_by_episode ON label_revisions(episode_id, revision);
    CREATE INDEX queue_by_state ON queue(state);
    "#,
    // 2: episode files cut off before their first record (a recorder killed at once): listed
    // once as empty so that they are not retried, and refused, on every start.
    r#"
    CREATE TABLE empty_episode_files (
        path          TEXT PRIMARY KEY,
        bytes         INTEGER NOT NULL CHECK (bytes >= 0),
        registered_at TEXT NOT NULL
    );
    "#,
];
