"""What `make adopt` takes as up to date (scripts/records.py adoptable): finished outputs no
option stamp is newer than, on adopted inputs, and the checkpoints of runs under way on
those inputs, among them a run being made again after its options changed (its old output
still beside its new checkpoint), which an adopt must not lose; and what `records` takes as
stale (left out of the records)."""

import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import records  # noqa: E402


def touch(path, t):
    with open(path, "a"):
        pass
    os.utime(path, (t, t))


class Adoptable(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="percola_adopt_")
        cache = self.cache = self.tmp.name
        os.makedirs(os.path.join(cache, "options"))
        # Stamps at t = 100, except the R = 8 static's, rewritten at t = 300 (its options changed).
        for s, t in (("prepare-base", 100), ("equilibrate-base", 100), ("shear-base-R8", 100),
                     ("shear-R8-gdstatic", 300), ("shear-R8-gd0.1", 100)):
            touch(os.path.join(cache, "options", s), t)
        # Outputs at t = 200 with their JSON lines.
        for name in ("bed-base.h5", "eq-base-gd0.1.h5", "shear-base-R8-static-base.h5", "shear-base-R8-gd0.1-base.h5"):
            touch(os.path.join(cache, name), 200)
            touch(os.path.join(cache, name + ".json"), 200)
        # The static run made again after t = 300: its checkpoint at 400, its old output beside it.
        touch(os.path.join(cache, "shear-base-R8-static-base.h5.ckpt.h5"), 400)
        # A run under way on an adopted input, with no output yet.
        touch(os.path.join(cache, "shear-base-R10-gd0.1-base.h5.ckpt.h5"), 250)
        touch(os.path.join(cache, "options", "shear-base-R10"), 100)
        touch(os.path.join(cache, "options", "shear-R10-gd0.1"), 100)

    def tearDown(self):
        self.tmp.cleanup()

    def test_stale_output_is_not_adopted_but_its_new_checkpoint_is_kept(self):
        got = records.adoptable(self.cache)
        self.assertIn("bed-base.h5", got)
        self.assertIn("eq-base-gd0.1.h5", got)
        self.assertIn("shear-base-R8-gd0.1-base.h5", got)
        self.assertNotIn("shear-base-R8-static-base.h5", got)
        self.assertIn("shear-base-R8-static-base.h5.ckpt.h5", got)
        self.assertIn("shear-base-R10-gd0.1-base.h5.ckpt.h5", got)

    def test_pack_takes_the_stale_output_as_stale(self):
        # `records` leaves it out (a restored study would otherwise take it as done).
        self.assertTrue(records.stale_output(self.cache, "shear-base-R8-static-base.h5"))
        self.assertFalse(records.stale_output(self.cache, "shear-base-R8-gd0.1-base.h5"))
        self.assertFalse(records.stale_checkpoint(self.cache, "shear-base-R8-static-base.h5"))

    def test_a_checkpoint_older_than_its_stamp_is_not_kept(self):
        touch(os.path.join(self.cache, "shear-base-R8-static-base.h5.ckpt.h5"), 250)
        self.assertNotIn("shear-base-R8-static-base.h5.ckpt.h5", records.adoptable(self.cache))


if __name__ == "__main__":
    unittest.main()
