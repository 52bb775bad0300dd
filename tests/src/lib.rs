//! Cross-crate tests of pipetrack live in `tests/tests/`: detector accuracy
//! on the synthetic standard set and on the labelled real photos
//! (`data/real`), asserting the thresholds the project promises.
