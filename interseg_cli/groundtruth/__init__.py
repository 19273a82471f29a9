"""interseg_cli.groundtruth: rules over recorded ground truth (ObjectContacts), shared by the
simulator's demonstrators, the features job's outcome columns, the labels and the metrics:
``contacts`` (the contact graph, its piles and singulation counts)."""
