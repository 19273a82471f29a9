"""interseg_cli.viz"""
