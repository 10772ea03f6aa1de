"""Flight recordings (`land --record DIR`, `campaign --record`): what crossed each link, the
frames the DUT received and the result, flushed as they come (docs/recording.md)."""

from companion.recording.recording import Recording, check_record_folder, open_recording

__all__ = ["Recording", "check_record_folder", "open_recording"]
