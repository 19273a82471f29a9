"""interseg_cli.perception"""
