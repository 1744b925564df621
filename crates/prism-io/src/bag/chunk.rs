//! The records of one decompressed chunk, read in order: what the MCAP and ROS 1 readers share.

use super::BagEvent;

/// A chunk's records in memory and the position of the next one.
#[derive(Default)]
pub(crate) struct Chunk {
    records: Vec<u8>,
    position: usize,
    /// The readable part of a chunk cut short: its last record may be partial.
    cut: bool,
}

impl Chunk {
    /// Starts reading `records`; `cut` when they are what a cut chunk yielded.
    pub(crate) fn load(&mut self, records: Vec<u8>, cut: bool) {
        *self = Chunk {
            records,
            position: 0,
            cut,
        };
    }

    /// The next event among the remaining records: `split` parses one record off the front of
    /// the bytes (its parts and its length), `event` makes it an event (`None` for records
    /// without one). A record running past the end of a complete chunk is an error, once;
    /// `None` when the chunk is done.
    pub(crate) fn next_event<'a, P>(
        &'a mut self,
        split: fn(&'a [u8]) -> Option<(P, usize)>,
        mut event: impl FnMut(P) -> Option<Result<BagEvent, String>>,
    ) -> Option<Result<BagEvent, String>> {
        let records = &self.records;
        while self.position < records.len() {
            match split(&records[self.position..]) {
                Some((parts, used)) => {
                    self.position += used;
                    if let Some(event) = event(parts) {
                        return Some(event);
                    }
                }
                None => {
                    self.position = records.len();
                    if !self.cut {
                        return Some(Err("a record runs past the end of its chunk".into()));
                    }
                }
            }
        }
        None
    }
}
