-- geoloc map store, schema version 4: what the session fusion consumed for each keyframe beyond
-- the keyframe row (engine fixes, attitude and height observations, the answered position), so
-- a resumed session replays it and gets back exactly the fusion state it had (issue 10 item 4).
-- `inputs` is the JSON form of db/database.h FusionInputsRecord (db/fusion_inputs_codec.h).
CREATE TABLE keyframe_fusion_inputs (
  session_id INTEGER NOT NULL,
  seq INTEGER NOT NULL CHECK (seq >= 1),
  inputs TEXT NOT NULL,
  PRIMARY KEY (session_id, seq),
  FOREIGN KEY (session_id, seq) REFERENCES keyframes(session_id, seq) ON DELETE CASCADE
) WITHOUT ROWID;
