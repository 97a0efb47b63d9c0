//! `sadp-sessions`: episode files (MCAP), the SQLite store, label revisions, the retraining
//! queue and training-set export (DESIGN.md §4.3–4.5, docs/FORMATS.md).

mod episode;

pub use episode::{
    CAMERA_FRAME_ID, ChannelInfo, EpisodeContents, EpisodeError, EpisodeReader, EpisodeWriter,
    EventLevel, EventRecord, FinishedEpisode, METADATA_NAME, RecoveryReport, StepRecord,
    TOPIC_EVENTS, TOPIC_FRAME, TOPIC_RGB, TOPIC_TARGET_POINTS, TOPIC_TCP, WORLD_FRAME_ID,
    WriterOptions,
};

mod hash;
mod store;

pub use hash::{sha256_file, sha256_path};
pub use store::{
    BundleRecord, EPISODES_DIR, EpisodeId, EpisodeRecord, EpisodeStatus, ExportId, ExportRecord,
    Holder, LOCK_FILE, LabelRevision, QueueEntry, QueueEntryId, QueueState, Registered,
    Registration, ReviewEvent, ReviewState, RevisionId, STORE_FILE, Store, StoreError, WriterLock,
};

mod export;

pub use export::{
    DATASET_FILE, EXPORT_POINTS, EncoderInfo, ExportError, ExportProgress, ExportReport,
    MANIFEST_FILE, MANIFEST_FORMAT, MANIFEST_VERSION, Manifest, ManifestEpisode, ManifestSegment,
    TensorInfo, export_training_set,
};
