# expect: got an empty document
