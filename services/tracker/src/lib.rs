//! pipetrack tracker stage (to be written).
